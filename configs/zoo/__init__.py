"""rl-zoo3 hyperparameter files of tractor-gym (``ppo.yml``; ``-conf tractor_gym.configs.zoo.ppo``)."""
