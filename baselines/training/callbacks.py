"""Training callbacks (floor 8): checkpoints, and the evaluation on the same ``val``
scenarios every time (with the VecNormalize statistics of the best model and the detour-window
RMSE per episode).

Imports: :mod:`baselines.training.envs`; ``stable_baselines3`` inside :func:`make_callbacks` (an
optional heavy dependency).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from baselines.training.envs import make_env

__all__ = ["make_callbacks"]


def make_callbacks(hp: dict, env_id: str, out: Path, seed: int, n_envs: int, env_config: dict):
    from stable_baselines3.common.callbacks import (  # optional heavy dependency
        BaseCallback,
        CallbackList,
        CheckpointCallback,
        EvalCallback,
    )
    from stable_baselines3.common.vec_env import VecNormalize

    class SaveVecNormalizeOnBest(BaseCallback):
        """Save the VecNormalize statistics that belong to the best model."""

        def _on_step(self) -> bool:
            venv = self.model.get_vec_normalize_env()
            if venv is not None:
                tmp = out / ".vecnormalize_best.pkl.tmp"
                venv.save(str(tmp))
                os.replace(tmp, out / "vecnormalize_best.pkl")
            return True

    class FixedScenarioEvalCallback(EvalCallback):
        """EvalCallback that evaluates on the SAME val scenarios (indices 0..n-1) every time.

        The explicit form: ``set_options({"index": 0})`` applies to the reset that SB3's
        ``evaluate_policy`` starts with (scenario 0); its later resets carry no seed, so the env
        moves to the next index (1, 2, ...). Without it each evaluation would see different
        scenarios and "best" would be noise."""

        eval_wall_s = 0.0  # wall time spent evaluating (train_stats.json: eval_share)
        detour_rmse_cm: tuple[tuple[float, ...], ...] = ()  # per evaluation, per episode

        def _log_success_callback(self, locals_: dict, globals_: dict) -> None:
            super()._log_success_callback(locals_, globals_)
            info = locals_["info"]
            if locals_["done"] and isinstance(info.get("episode_metrics"), dict):
                v = info["episode_metrics"].get("detour_lateral_rmse_cm")
                self._detour_buffer.append(float("nan") if v is None else float(v))

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.set_options({"index": 0})
                self._detour_buffer: list[float] = []
                t0 = time.perf_counter()
                ok = super()._on_step()
                self.eval_wall_s += time.perf_counter() - t0
                if self.log_path is not None and self._detour_buffer:
                    # evaluations.npz as SB3 wrote it, plus the ranking metric per episode
                    self.detour_rmse_cm = (*self.detour_rmse_cm, tuple(self._detour_buffer))
                    with np.load(self.log_path + ".npz") as f:
                        arrays = {k: f[k] for k in f.files}
                    arrays["detour_lateral_rmse_cm"] = np.array(self.detour_rmse_cm)
                    np.savez(self.log_path, **arrays)
                return ok
            return super()._on_step()

    cbs = []
    eval_cb = None
    ckpt_freq = int(hp.get("checkpoint_freq") or 0)
    if ckpt_freq > 0:
        cbs.append(
            CheckpointCallback(
                save_freq=max(1, ckpt_freq // n_envs),
                save_path=str(out / "checkpoints"),
                name_prefix="ppo",
                save_vecnormalize=True,
                save_replay_buffer=False,
            )
        )
    ev = hp.get("eval")
    eval_env = None
    if ev:
        eval_config = dict(env_config, split=ev.get("split", "val"))
        eval_env = make_env(
            env_id, 1, seed + 10_000, eval_config, "dummy", interface=hp.get("interface")
        )
        norm = hp.get("normalize") or {}
        if norm:
            eval_env = VecNormalize(
                eval_env,
                training=False,
                norm_obs=norm.get("norm_obs", True),
                norm_reward=False,
                clip_obs=norm.get("clip_obs", 10.0),
            )
        eval_cb = FixedScenarioEvalCallback(
                eval_env,
                n_eval_episodes=int(ev.get("n_episodes", 25)),
                eval_freq=max(1, int(ev.get("freq", 25_000)) // n_envs),
                log_path=str(out),
                best_model_save_path=str(out),
                deterministic=True,
                callback_on_new_best=SaveVecNormalizeOnBest(),
                verbose=0,
            )
        prev = out / "evaluations.npz"
        if prev.is_file():  # a resumed run: keep the evaluations (and the best) made before
            with np.load(prev) as f:
                eval_cb.evaluations_timesteps = [int(t) for t in f["timesteps"]]
                eval_cb.evaluations_results = [list(r) for r in f["results"]]
                eval_cb.evaluations_length = [list(r) for r in f["ep_lengths"]]
                if "successes" in f.files:
                    eval_cb.evaluations_successes = [list(r) for r in f["successes"]]
                if "detour_lateral_rmse_cm" in f.files:
                    eval_cb.detour_rmse_cm = tuple(tuple(r) for r in f["detour_lateral_rmse_cm"])
                if len(f["results"]):
                    eval_cb.best_mean_reward = float(np.max(np.mean(f["results"], axis=1)))
        cbs.append(eval_cb)
    return CallbackList(cbs), eval_env, eval_cb
