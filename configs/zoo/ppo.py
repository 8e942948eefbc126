"""rl-zoo3's ``-conf tractor_gym.configs.zoo.ppo``: the hyperparameters of ``ppo.yml`` beside this
file, found wherever tractor-gym is installed (rl-zoo3 imports a non-file ``-conf`` as a module
and reads its ``hyperparams``)."""

from __future__ import annotations

from pathlib import Path

import yaml

YAML_PATH = Path(__file__).with_name("ppo.yml")

hyperparams: dict = yaml.safe_load(YAML_PATH.read_text())
