"""Progress lines for SB3 training runs that show no progress bar (``train_ppo --no-progress``).

One line every ``interval`` timesteps (timesteps done of the total, fps, elapsed time, ETA, the
mean reward, length and success rate of the last 100 training episodes) and one line after each
evaluation of an ``EvalCallback`` (mean +- sd reward, success rate, best so far)::

    [progress] 7500/150000 timesteps (5.0 %) | 812 fps | 9 s elapsed, eta 175 s | episodes (last 38): reward -0.52, length 873, success 1.00
    [eval] 25000 timesteps: reward -0.41 +- 0.20 over 25 episodes, success 0.96 | best -0.38
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

__all__ = ["ProgressLogger", "find_callback", "with_progress_lines"]

DEFAULT_LINES = 20  # progress lines per run when no interval is given


class ProgressLogger(BaseCallback):
    """Print training progress every ``interval`` timesteps and each evaluation's result.

    ``total_timesteps`` is the run's target (a resumed run counts from the model's
    ``num_timesteps``); ``interval`` defaults to 1/20 of it. ``eval_callback`` (optional) is
    watched for new entries in ``evaluations_timesteps``; place this callback after it in a
    ``CallbackList`` so an evaluation is reported on the step it happens.
    """

    def __init__(
        self,
        total_timesteps: int,
        interval: int | None = None,
        eval_callback: EvalCallback | None = None,
        stream: TextIO | None = None,
    ) -> None:
        super().__init__(verbose=0)
        if int(total_timesteps) <= 0:
            raise ValueError(f"total_timesteps must be > 0, got {total_timesteps!r}")
        if interval is not None and int(interval) <= 0:
            raise ValueError(f"interval must be > 0 timesteps, got {interval!r}")
        self.total_timesteps = int(total_timesteps)
        self.interval = int(interval) if interval else max(1, self.total_timesteps // DEFAULT_LINES)
        self.eval_callback = eval_callback
        self.stream = stream
        self.lines: list[str] = []
        self._t0 = 0.0
        self._start = 0
        self._next = 0
        self._last_reported = -1
        self._n_evals = 0

    # ------------------------------------------------------------------------------ output
    def _emit(self, line: str) -> None:
        self.lines.append(line)
        print(line, file=self.stream or sys.stdout, flush=True)

    def _progress_line(self) -> str:
        done = int(self.num_timesteps)
        elapsed = time.perf_counter() - self._t0
        fps = (done - self._start) / elapsed if elapsed > 0 else float("nan")
        left = max(0, self.total_timesteps - done)
        eta = f"{left / fps:.0f} s" if fps > 0 else "?"
        pct = 100.0 * done / self.total_timesteps
        line = (
            f"[progress] {done}/{self.total_timesteps} timesteps ({pct:.1f} %) | {fps:.0f} fps | "
            f"{elapsed:.0f} s elapsed, eta {eta}"
        )
        episodes = list(self.model.ep_info_buffer or [])
        if episodes:
            r = np.mean([e["r"] for e in episodes])
            n = np.mean([e["l"] for e in episodes])
            line += f" | episodes (last {len(episodes)}): reward {r:.3g}, length {n:.0f}"
            succ = [float(e["is_success"]) for e in episodes if "is_success" in e]
            if succ:
                line += f", success {np.mean(succ):.2f}"
        return line

    def _eval_line(self) -> str:
        ev = self.eval_callback
        assert ev is not None
        res = np.asarray(ev.evaluations_results[-1], dtype=float)
        line = (
            f"[eval] {int(ev.evaluations_timesteps[-1])} timesteps: reward {res.mean():.3g} "
            f"+- {res.std():.2g} over {res.size} episodes"
        )
        if len(ev.evaluations_successes) >= len(ev.evaluations_timesteps):
            line += f", success {np.mean(ev.evaluations_successes[-1]):.2f}"
        return line + f" | best {ev.best_mean_reward:.3g}"

    # --------------------------------------------------------------------------- callbacks
    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self._start = int(self.num_timesteps)
        self._next = (self._start // self.interval + 1) * self.interval
        self._n_evals = len(self.eval_callback.evaluations_timesteps) if self.eval_callback else 0
        self._emit(
            f"[progress] training {self._start} -> {self.total_timesteps} timesteps, "
            f"a line every {self.interval}"
        )

    def _on_step(self) -> bool:
        ev = self.eval_callback
        if ev is not None and len(ev.evaluations_timesteps) > self._n_evals:
            self._n_evals = len(ev.evaluations_timesteps)
            self._emit(self._eval_line())
        if self.num_timesteps >= self._next:
            self._emit(self._progress_line())
            self._last_reported = int(self.num_timesteps)
            self._next = (int(self.num_timesteps) // self.interval + 1) * self.interval
        return True

    def _on_training_end(self) -> None:
        if self._last_reported != int(self.num_timesteps):
            self._emit(self._progress_line())
            self._last_reported = int(self.num_timesteps)


def find_callback(callback: BaseCallback | None, cls: type[BaseCallback]) -> BaseCallback | None:
    """The first callback of type ``cls`` in ``callback`` (searching nested ``CallbackList``s)."""
    if callback is None:
        return None
    if isinstance(callback, cls):
        return callback
    if isinstance(callback, CallbackList):
        for cb in callback.callbacks:
            found = find_callback(cb, cls)
            if found is not None:
                return found
    return None


def with_progress_lines(
    callbacks: BaseCallback | None, total_timesteps: int, interval: int | None = None
) -> CallbackList:
    """``callbacks`` followed by a ``ProgressLogger`` that also reports their ``EvalCallback``."""
    ev = find_callback(callbacks, EvalCallback)
    logger = ProgressLogger(total_timesteps, interval=interval, eval_callback=ev)  # type: ignore[arg-type]
    return CallbackList([*([callbacks] if callbacks is not None else []), logger])
