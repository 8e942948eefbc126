"""The rl-zoo3 route (floor 8, beside :mod:`baselines.training.envs`): the learned interface as
rl-zoo3's ``env_wrapper``, train_ppo's ``init_zero`` as its ``callback``, and a zoo run gathered
into a folder that ``sb3:FOLDER`` scores.

``configs/zoo/ppo.yml`` names :class:`ZooInterfaceWrapper` with the ``interface:`` block of
``configs/ppo.yaml`` as its keyword arguments (rl-zoo3 2.9.2's ``get_wrapper_class``: a list of
``{"module.Class": kwargs}``; it wraps every env rl-zoo3 makes, training, evaluation and
``rl_zoo3.enjoy``, outside SB3's ``Monitor``, as train_ppo's scalar path does) and
:class:`InitZeroCallback` as its ``callback`` (the policy starts as the residual's base agent).

``python -m baselines.zoo folder RUN OUT`` copies a zoo run's ``TractorAvoid-v0.zip`` and
``vecnormalize.pkl`` into OUT and writes ``OUT/config.yaml`` (``hyperparams.env_config`` and
``hyperparams.interface`` from the run's own ``config.yml``, the residual base's parameters as
tuned now, which is what the wrapper used when the run trained) for ``python -m baselines.sb3_io
convert OUT`` and then ``sb3:OUT`` (a :class:`baselines.agents.learned.LearnedAgent`).

Imports: :mod:`baselines.agents` (the interface, the registry), :mod:`baselines.training.config`,
:mod:`~baselines.training.policy_init`, ``tractor_gym``; ``stable_baselines3`` at the top
(the callback's base class: rl-zoo3, the module's one user, imports SB3 anyway).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from baselines.agents.interface import InterfaceSpec, InterfaceWrapper, residual_action_type
from baselines.agents.registry import make_agent
from baselines.training.config import ENV_ID, check_hyperparams
from baselines.training.policy_init import init_policy_mean
from tractor_gym.limits import read_bounded
from tractor_gym.utils import atomic_write_bytes, atomic_write_text, to_plain

__all__ = ["CALLBACK", "WRAPPER", "InitZeroCallback", "ZooInterfaceWrapper", "gather_run", "main", "read_zoo_config", "run_config"]

#: the ``env_wrapper`` entry of configs/zoo/ppo.yml (rl-zoo3 imports it by this name)
WRAPPER = "baselines.training.zoo.ZooInterfaceWrapper"
#: the ``callback`` entry of configs/zoo/ppo.yml (train_ppo's ``init_zero: true``)
CALLBACK = "baselines.training.zoo.InitZeroCallback"


class ZooInterfaceWrapper(InterfaceWrapper):
    """:class:`~baselines.agents.interface.InterfaceWrapper` with the interface's keys as keyword
    arguments (``history``, ``residual``, ``residual_scale``, ``detour_weight``, ...: the
    ``interface:`` block of a training config), as rl-zoo3's ``env_wrapper`` passes them. A
    residual's action mode must be the env's (``env_kwargs.config.action_type``)."""

    def __init__(self, env: gym.Env, **interface: Any):
        spec = InterfaceSpec.from_config(interface)
        want = residual_action_type(spec.residual)
        have = env.unwrapped.config.get("action_type")
        if want is not None and have != want:
            raise ValueError(
                f"env_wrapper: interface.residual {spec.residual!r} drives the {want!r} action "
                f"mode, but env_kwargs.config.action_type is {have!r}"
            )
        super().__init__(env, spec)


class InitZeroCallback(BaseCallback):
    """train_ppo's ``init_zero``: at the start of a new run (no timesteps yet) the policy's mean
    head is scaled down 100x and its bias zeroed (:func:`~baselines.training.policy_init.
    init_policy_mean`), so a residual policy starts as its base agent. A continued run
    (``rl_zoo3.train -i``) is left as it is."""

    def _on_training_start(self) -> None:
        if self.model.num_timesteps == 0:
            init_policy_mean(self.model, "zero", {})

    def _on_step(self) -> bool:
        return True


# ---------------------------------------------------------------------------- zoo run folder
class _ZooConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader plus the one Python tag rl-zoo3's ``config.yml`` holds (an
    ``OrderedDict`` of the hyperparameters, written by ``yaml.dump``), read as a plain dict of
    its (key, value) pairs; no other Python tag is accepted and nothing is executed."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    (seq,) = loader.construct_sequence(node, deep=True)
    return {str(k): v for k, v in seq}


_ZooConfigLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict
)


def read_zoo_config(path: str | Path) -> dict[str, Any]:
    """The hyperparameters an rl-zoo3 run recorded (``RUN/<env id>/config.yml``), bounded in
    size; a ValueError naming the file otherwise."""
    text = read_bounded(path, "zoo config")
    try:
        data = yaml.load(text, Loader=_ZooConfigLoader)  # a SafeLoader subclass
    except (yaml.YAMLError, ValueError, TypeError) as exc:
        raise ValueError(f"zoo config {str(path)!r}: not an rl-zoo3 config.yml ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"zoo config {str(path)!r}: not an rl-zoo3 config.yml (no hyperparameters)")
    return data


def _interface_of(env_wrapper: Any, where: str) -> dict[str, Any] | None:
    """The interface keys of ``env_wrapper`` (rl-zoo3's forms: a name, a {name: kwargs}
    mapping or a list of either), None when it does not name :data:`WRAPPER`."""
    items = env_wrapper if isinstance(env_wrapper, list) else [env_wrapper]
    found = None
    for item in items:
        if item is None:
            continue
        name, kwargs = (item, {}) if isinstance(item, str) else (next(iter(item)), next(iter(item.values())))
        if name == WRAPPER:
            if not isinstance(kwargs, dict):
                raise ValueError(f"{where}: env_wrapper {WRAPPER} kwargs must be a mapping, got {kwargs!r}")
            found = dict(kwargs)
        else:
            raise ValueError(f"{where}: env_wrapper {name!r} is not tractor-gym's ({WRAPPER})")
    return found


def run_config(zoo_hp: dict[str, Any], where: str = "zoo config") -> dict[str, Any]:
    """The ``config.yaml`` record of a zoo run for :mod:`baselines.agents.learned`:
    ``hyperparams.env_config`` (``env_kwargs.config``), ``hyperparams.interface`` (the
    wrapper's keyword arguments, the residual base's parameters recorded) and ``algo``."""
    env_kwargs = zoo_hp.get("env_kwargs") or {}
    if isinstance(env_kwargs, str) or not isinstance(env_kwargs, dict):
        raise ValueError(f"{where}: env_kwargs must be a mapping, got {env_kwargs!r}")
    hp: dict[str, Any] = {"algo": "ppo", "env_config": dict(env_kwargs.get("config") or {})}
    iface = _interface_of(zoo_hp.get("env_wrapper"), where)
    if iface:
        InterfaceSpec.from_config(iface)  # bad keys: an error naming the key, here
        if iface.get("residual") and iface.get("residual_params") is None:
            iface["residual_params"] = make_agent(iface["residual"]).params()
        hp["interface"] = iface
    check_hyperparams(hp, f"{where} hyperparams")
    return {"env_id": ENV_ID, "source": "rl-zoo3", "hyperparams": hp}


def gather_run(run: str | Path, out: str | Path, env_id: str = ENV_ID) -> Path:
    """Copy the zoo run ``run`` (``logs/ppo/<env id>_N``) into ``out``: ``model.zip``,
    ``vecnormalize.pkl`` and ``config.yaml`` (:func:`run_config`). An ``out`` that already holds
    a model is refused (nothing overwrites user results)."""
    run, out = Path(run), Path(out)
    model = run / f"{env_id}.zip"
    vecnorm = run / env_id / "vecnormalize.pkl"
    cfg = run / env_id / "config.yml"
    for p in (model, cfg):
        if not p.is_file():
            raise ValueError(f"zoo run {str(run)!r}: no {p.relative_to(run)} (an rl_zoo3.train run folder?)")
    if any((out / n).exists() for n in ("model.zip", "agent.json", "config.yaml")):
        raise ValueError(f"{str(out)!r} already holds a model: choose another folder")
    record = run_config(read_zoo_config(cfg), str(cfg))
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "model.zip", model.read_bytes())
    if vecnorm.is_file():
        shutil.copyfile(vecnorm, out / "vecnormalize.pkl")
    atomic_write_text(out / "config.yaml", yaml.safe_dump(to_plain(record), sort_keys=False))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m baselines.zoo",
        description="Gather an rl_zoo3.train run into a folder for 'python -m baselines.sb3_io "
        "convert' and the leaderboard's sb3:FOLDER.",
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("folder", help="copy RUN's model and VecNormalize, write OUT/config.yaml")
    f.add_argument("run", metavar="RUN", help="the zoo run, e.g. logs/ppo/TractorAvoid-v0_1")
    f.add_argument("out", metavar="OUT")
    args = p.parse_args(argv)
    try:
        out = gather_run(args.run, args.out)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{out}: model.zip, vecnormalize.pkl, config.yaml (next: python -m baselines.sb3_io convert {out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
