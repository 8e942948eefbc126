"""TractorAvoid-v0 as a Gymnasium ``VectorEnv``: N tractors stepped in one call (floor 5).

``gym.make_vec("TractorAvoid-v0", num_envs=N)`` returns a :class:`TractorAvoidVectorEnv` (the
id's ``vector_entry_point``); ``vectorization_mode="sync"`` / ``"async"`` still give Gymnasium's
Sync/AsyncVectorEnv over scalar envs. See ``docs/env.md`` ("Vector env").

One simulation core: each step is one compiled call,
:func:`~tractor_gym.step_kernel.batch_step`, over the sub-envs' state held as rows of ``(N, k)``
arrays (each sub-env's own arrays are those rows: ``TractorAvoidEnv.adopt_state`` after every
reset), running the scalar env's compiled step (``begin_step`` and the end of ``end_step``, the
same functions as ``env_step``) for every sub-env that needs no Python and writing its
observation, reward, flags and step-info row into the batch's outputs. The others (pymunk's
swept test where the prefilter cannot rule contact out, new random numbers from numpy, a full
series buffer) take the scalar env's own step,
:meth:`~tractor_gym.envs.tractor_avoid.TractorAvoidEnv.advance`, and so do ends and resets; so a
sub-env's episode equals the scalar env's for the same split, index, seed and actions.
``batched_steps`` / ``python_steps`` count the sub-env steps of each kind. The step info comes
as typed columns of the rows (no per-sub-env dict, no ``dtype=object`` columns); the scenario
source (plans and collision worlds) is shared by the sub-envs, with the plan store. Before
each step the vector env takes in what happened to a sub-env behind its back: a reset
(``call("reset", ...)`` or ``envs.envs[k].reset(...)``: its new arrays are bound), steps
(``call("step", ...)``, ``envs.envs[k].step(...)``: the arrays they drew are read again; each
sub-env flags them itself, ``TractorAvoidEnv.watch``), and a sub-env whose episode such a step
ended must be reset first (RuntimeError). ``sim.sweep_every_step`` lives in the state
(``S_FORCE``), so the compiled step honours it.

Sub-env resets follow the scalar env's rules (``docs/env.md``: a seed is a seed, ``seed % N``,
``options["index"]``), per sub-env; an unseeded sub-env skips the scenarios the others play, so
unseeded sub-envs never play the same scenario at the same time (on ``train`` while the pool
allows).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from tractor_gym import generator
from tractor_gym import step_kernel as sk
from tractor_gym.envs.tractor_avoid import (
    STEP_INFO_ARRAYS,
    STEP_INFO_FLAGS,
    STEP_INFO_INTS,
    STEP_INFO_LAYOUT,
    STEP_INFO_WIDTH,
    TractorAvoidEnv,
)

__all__ = ["TractorAvoidVectorEnv"]

#: (key, dtype, first column, width) of every step-info column in the rows of advance
_COLUMNS: tuple[tuple[str, type, int, int], ...] = tuple(
    (key, bool if key in STEP_INFO_FLAGS else (np.int64 if key in STEP_INFO_INTS else np.float64),
     off, width)
    for key, off, width in STEP_INFO_LAYOUT
)
_PER_ENV_OPTIONS = ("index", "scenario")  # reset options that may be given per sub-env
_TRAIN_REDRAWS = 64  # draws of an unseeded train index before accepting one in play


def _is_seed(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)) and (
        value >= 0
    )


def _reset_seeds(seed: Any, n: int) -> list[int | None]:
    """The sub-envs' seeds of ``reset(seed=...)`` as Python ints (or None): one integer seeds
    sub-env k with ``seed + k``; a sequence (or array) holds one integer or None per sub-env.
    Anything else, a negative or a non-integer, is a ValueError naming it."""
    if seed is None:
        return [None] * n
    if _is_seed(seed):
        return [int(seed) + k for k in range(n)]
    if isinstance(seed, (int, float, np.number, np.bool_, str, bytes)) or not isinstance(
        seed, (Sequence, np.ndarray)
    ):
        raise ValueError(
            f"reset seed must be an integer >= 0, a sequence of num_envs = {n} such integers "
            f"(or None), or None, got {seed!r}"
        )
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"reset seed: a list must have num_envs = {n} seeds, got {len(seeds)}")
    for k, value in enumerate(seeds):
        if value is not None and not _is_seed(value):
            raise ValueError(f"reset seed[{k}] must be an integer >= 0 or None, got {value!r}")
    return [None if value is None else int(value) for value in seeds]


def _per_env(options: Mapping[str, Any], n: int) -> list[dict[str, Any]]:
    """The reset options of each sub-env: ``index`` and ``scenario`` may be sequences of ``n``
    (one per sub-env; ``None`` entries leave that sub-env's choice to the rules)."""
    out = [dict(options) for _ in range(n)]
    for key in _PER_ENV_OPTIONS:
        val = options.get(key)
        if isinstance(val, (list, tuple, np.ndarray)):
            if len(val) != n:
                raise ValueError(
                    f"options['{key}'] given per sub-env must have num_envs = {n} entries, "
                    f"got {len(val)}"
                )
            for k in range(n):
                if val[k] is None:
                    out[k].pop(key)
                else:
                    out[k][key] = val[k].item() if isinstance(val[k], np.generic) else val[k]
    return out


def _autoreset_mode(spec: str | AutoresetMode) -> AutoresetMode:
    """An :class:`AutoresetMode` from the enum, its value (``"NextStep"``) or a snake-case name
    (``"next_step"``, ``"same_step"``, ``"disabled"``)."""
    if isinstance(spec, AutoresetMode):
        return spec
    if isinstance(spec, str):
        norm = spec.replace("_", "").replace("-", "").lower()
        for mode in AutoresetMode:
            if mode.value.lower() == norm:
                return mode
    raise ValueError(
        f"autoreset_mode must be one of 'next_step', 'same_step', 'disabled' (or an "
        f"AutoresetMode), got {spec!r}"
    )


def _merge(infos: dict[str, Any], other: dict[str, Any]) -> None:
    """Merge batched ``other`` (reset infos of some rows) into ``infos`` (step infos of the
    others) in place, as Gymnasium's ``_add_info`` would have written them into one array."""
    for key, val in other.items():
        if key.startswith("_"):
            continue
        mask = other[f"_{key}"]
        have = infos.get(key)
        if have is None:
            infos[key] = val
            infos[f"_{key}"] = mask
        elif have.dtype == val.dtype and have.shape == val.shape:
            have[mask] = val[mask]
            infos[f"_{key}"] = infos[f"_{key}"] | mask
        else:  # pragma: no cover - the step and reset infos share float64 keys only
            raise TypeError(f"info key {key!r}: step and reset values differ in type")


class TractorAvoidVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` TractorAvoid-v0 sub-envs stepped in one call (see the module docstring).

    Arguments: ``num_envs``, ``config`` (the scalar env's config, shared by every sub-env),
    ``render_mode`` (None or ``"rgb_array"``: :meth:`render` returns a tuple of frames),
    ``autoreset_mode`` (``"next_step"``, Gymnasium's default and what its observation wrappers
    need; ``"same_step"``: a finished sub-env is reset in the same step, its last observation
    and info in ``info["final_obs"]`` / ``info["final_info"]``; ``"disabled"``: reset finished
    sub-envs with ``reset(options={"reset_mask": mask})``), ``plan_store`` (as the scalar
    env's: a directory, None for ``$TRACTOR_GYM_PLAN_STORE``, False for none).

    ``reset(seed=...)``: None, an int (sub-env k gets ``seed + k``, as Gymnasium's vector envs
    do) or a list of ``num_envs`` seeds; ``options`` as the scalar env's, and
    ``options["index"]`` / ``options["scenario"]`` may be a sequence with one entry per sub-env.
    Info: the scalar env's keys as batched columns with Gymnasium's ``_key`` masks (bool columns
    for the flags), ``episode_metrics`` batched key by key for the sub-envs that ended.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        config: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        plan_store: str | Path | bool | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or (
            num_envs < 1
        ):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        mode = _autoreset_mode(autoreset_mode)
        self.num_envs = n = int(num_envs)
        self.render_mode = render_mode
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        first = TractorAvoidEnv(config=config, render_mode=render_mode, plan_store=plan_store)
        self.envs: list[TractorAvoidEnv] = [first] + [
            TractorAvoidEnv(config=first.config, render_mode=render_mode, plan_store=False)
            for _ in range(n - 1)
        ]
        shared = first.scenarios  # one plan cache (and plan store) for every sub-env
        for env in self.envs[1:]:
            env.scenarios = shared
        #: sub-env k reset or stepped since the batch last bound / read it (TractorAvoidEnv.watch)
        self._moved = np.zeros(n, dtype=bool)
        for k, env in enumerate(self.envs):
            env.watch(self._moved, k)
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_fields = first.observation_fields
        self._obs = np.zeros((n, *self.single_observation_space.shape), dtype=np.float32)
        self._rows = np.zeros((n, STEP_INFO_WIDTH))  # the step info rows of advance
        self._autoreset = np.zeros(n, dtype=bool)  # NEXT_STEP: reset at the next step
        self._done = np.zeros(n, dtype=bool)  # DISABLED: ended, waiting for reset_mask
        self._unseeded = np.zeros(n, dtype=bool)  # scenario from the shared cursor / redraw
        self._started = False
        # the batched step (step_kernel.batch_step): sub-env k's state arrays are row k of
        # these (TractorAvoidEnv.adopt_state after each reset), its other arrays entry k of the
        # typed lists (TractorAvoidEnv.kernel_arrays order), its action ranges row k of _amap
        self._sv = np.zeros((n, sk.N_SIM_STATE))
        self._tv = np.zeros((n, sk.N_TRACTOR))
        self._ev = np.zeros((n, sk.N_ENV))
        self._amap = np.zeros((n, 4))
        self._lists: tuple[Any, ...] | None = None  # built at the first reset
        self._free = np.zeros(n, dtype=bool)  # the last step ran in the compiled loop
        self._status = np.zeros(n, dtype=np.int64)
        self._bound_resets = [0] * n  # sub-env k's resets when the batch bound it
        #: sub-env steps run in the compiled loop / by the sub-env's own (Python) step
        self.batched_steps = 0
        self.python_steps = 0

    # ------------------------------------------------------------------------------- scenarios
    def _in_play(self, skip: int) -> set[tuple[str, int]]:
        return {
            key for j, env in enumerate(self.envs)
            if j != skip and (key := env.episode_key) is not None
        }

    def _unseeded_index(self, k: int, options: Mapping[str, Any]) -> int | None:
        """The index for an unseeded reset of sub-env ``k``: the scalar rule's (on a bounded
        split the next index, cycling; on ``train`` a draw from the sub-env's ``np_random``),
        moved on (bounded split) or redrawn (``train``, bounded by the pool) while another
        sub-env plays it. None when every scenario of the split is in play."""
        env = self.envs[k]
        split = options.get("split", env.split)
        if split not in generator.SPLITS:
            return None  # the scalar reset raises with its message
        busy = {i for s, i in self._in_play(k) if s == split}
        size = generator.split_size(split)
        if size is None:
            index = env.draw_train_index()
            for _ in range(_TRAIN_REDRAWS):
                if index not in busy:
                    break
                index = env.draw_train_index()
            return index
        start = env.next_index(split)
        for step in range(size):
            index = (start + step) % size
            if index not in busy:
                return index
        return None

    def _reset_one(
        self, k: int, seed: int | None, options: dict[str, Any]
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is None and self._unseeded[k] and "index" not in options and (
            "scenario" not in options
        ):
            index = self._unseeded_index(k, options)
            if index is not None:
                options = {**options, "index": index}
        out = self.envs[k].reset(seed=seed, options=options)
        self._bind(k)
        return out

    def _bind(self, k: int) -> None:
        """Sub-env ``k``'s new episode into the batched step's arrays."""
        env = self.envs[k]
        env.adopt_state(self._sv[k], self._tv[k], self._ev[k])
        self._bound_resets[k] = env.resets
        self._amap[k] = env.action_ranges
        self._free[k] = False
        self._read_arrays(k)
        self._moved[k] = False

    def _read_arrays(self, k: int) -> None:
        """Sub-env ``k``'s current arrays into the typed lists (after a reset, or steps that
        may have drawn new random blocks or grown the series buffer)."""
        env = self.envs[k]
        if self._lists is not None:
            for lst, arr in zip(self._lists, env.kernel_arrays, strict=True):
                sk.list_set(lst, k, arr)

    def _build_lists(self) -> None:
        """The typed lists of the sub-envs' arrays (``TractorAvoidEnv.kernel_arrays``)."""
        n = self.num_envs
        cols = list(zip(*(env.kernel_arrays for env in self.envs), strict=True))
        lists = tuple(sk.list_filled(col[0], n) for col in cols)
        for lst, col in zip(lists, cols, strict=True):
            for k in range(1, n):
                sk.list_set(lst, k, col[k])
        self._lists = lists

    # ------------------------------------------------------------------------------- reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | np.ndarray | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        seeds = _reset_seeds(seed, n)
        if seed is not None:  # the vector env's own generator (unused by the sub-envs)
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seeds[0])
        options = {} if options is None else dict(options)
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        else:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},), got {mask!r}"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] must hold at least one True")
            if not self._started and not mask.all():
                raise ValueError("the first reset must reset every sub-env (no reset_mask)")
        per_env = _per_env(options, n)
        infos: dict[str, Any] = {}
        for k in np.flatnonzero(mask):
            k = int(k)
            self._unseeded[k] = seeds[k] is None and (
                not self._started or self._unseeded[k] or bool(mask.all())
            )
            self._obs[k], info = self._reset_one(k, seeds[k], per_env[k])
            infos = self._add_info(infos, info, k)
        if self._lists is None:
            self._build_lists()
        self._autoreset[mask] = False
        self._done[mask] = False
        self._started = True
        return self._obs.copy(), infos

    # ------------------------------------------------------------------------------- step
    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        self._sync_sub_envs(strict=True)
        n = self.num_envs
        acts = np.asarray(actions)
        if acts.shape != (n, *self.single_action_space.shape):
            raise ValueError(
                f"actions must have shape ({n}, {self.single_action_space.shape[0]}), "
                f"got {acts.shape}"
            )
        if acts.dtype.kind not in "fiub":  # complex too: before any sub-env moves
            raise ValueError(f"actions must be real numbers, got dtype {acts.dtype}")
        bad = ~np.isfinite(acts).all(axis=1) if acts.dtype.kind == "f" else None
        if bad is not None and bad.any():  # before any sub-env moves: the batch stays in step
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"actions[{k}] must be finite, got {acts[k].tolist()}")
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._done.any():
            raise RuntimeError(
                f"sub-envs {np.flatnonzero(self._done).tolist()} have ended: reset them with "
                "reset(options={'reset_mask': mask}) (autoreset_mode 'disabled')"
            )
        rewards = np.zeros(n, dtype=np.float64)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        rows = self._rows
        envs = self.envs
        obs = self._obs
        auto = self._autoreset
        # the compiled loop steps every sub-env that needs no Python; then Python steps the
        # rest with the scalar env's own step (pymunk's swept test, new random numbers)
        status = self._status
        lists = self._lists
        assert lists is not None
        batched = sk.batch_step(
            ~auto, np.ascontiguousarray(acts, dtype=np.float64), self._amap, self._sv,
            self._tv, self._ev, *lists, obs, rows, rewards, terminated, truncated, status,
        )
        self.batched_steps += batched
        free, moved = self._free, self._moved
        if batched < n:
            slow = np.flatnonzero(status == sk.B_PYTHON).tolist()
            self.python_steps += len(slow)
            normals_l, sensor_l, series_l = lists[4], lists[5], lists[7]
            for k in slow:
                env = envs[k]
                o, r, te, tr, row = env.advance(acts[k])
                obs[k] = o
                rewards[k] = r
                terminated[k] = te
                truncated[k] = tr
                rows[k] = row
                free[k] = False
                arrays = env.kernel_arrays  # the normals and the series may be new arrays
                sk.list_set(normals_l, k, arrays[4])
                sk.list_set(sensor_l, k, arrays[5])
                sk.list_set(series_l, k, arrays[7])
                moved[k] = False  # its own step, read above
        stepped_mask = (status & sk.B_STEPPED) != 0
        # a compiled step leaves no contact in progress: told at once (not at the sub-env's next
        # Python step), so a sub-env pickled or stepped on its own is never stale
        for k in np.flatnonzero(stepped_mask & ~free).tolist():
            envs[k].sim.after_free_steps()
        free |= stepped_mask
        if batched:
            for k in np.flatnonzero(status & sk.B_NEED).tolist():
                envs[k].sim.place_world()
        done = terminated | truncated
        ended = np.flatnonzero(done).tolist()
        metrics: dict[str, Any] = {}
        for k in ended:
            if stepped_mask[k]:
                envs[k].end_episode(rows[k])
            metrics = self._add_info(metrics, envs[k].episode_metrics(), k)
        reset_infos: dict[str, Any] = {}
        for k in np.flatnonzero(auto).tolist():  # NEXT_STEP: reset now, the action ignored
            obs[k], info = self._reset_one(k, None, {})
            reset_infos = self._add_info(reset_infos, info, k)
        stepped = np.flatnonzero(~auto).tolist()
        infos = self._columns(stepped, rows)
        if ended:
            infos["episode_metrics"] = metrics
            mask = np.zeros(n, dtype=bool)
            mask[ended] = True
            infos["_episode_metrics"] = mask
        if mode == AutoresetMode.NEXT_STEP:
            auto[:] = done
            _merge(infos, reset_infos)
        elif mode == AutoresetMode.SAME_STEP and ended:
            infos = self._same_step_reset(infos, ended, obs)
        elif mode == AutoresetMode.DISABLED:
            self._done |= done
        return obs.copy(), rewards, terminated, truncated, infos

    def _same_step_reset(
        self, infos: dict[str, Any], ended: list[int], obs: np.ndarray
    ) -> dict[str, Any]:
        """Gymnasium's SAME_STEP layout: ``final_obs`` / ``final_info`` for the sub-envs that
        ended (their step info), then their reset info at the top level in their rows."""
        n = self.num_envs
        final_obs = np.full(n, None, dtype=object)
        final_info: dict[str, Any] = {}
        mask = np.zeros(n, dtype=bool)
        mask[ended] = True
        for k in ended:
            final_obs[k] = obs[k].copy()
        for key, val in infos.items():
            if key.startswith("_"):
                continue
            m = infos.get(f"_{key}")
            if isinstance(val, dict):
                final_info[key] = val
                final_info[f"_{key}"] = m
            else:
                sel = np.zeros_like(val)
                sel[mask] = val[mask]
                final_info[key] = sel
                final_info[f"_{key}"] = mask.copy()
                if m is not None:
                    keep = m & ~mask
                    val[mask] = 0
                    infos[f"_{key}"] = keep
        infos.pop("episode_metrics", None)
        infos.pop("_episode_metrics", None)
        resets: dict[str, Any] = {}
        for k in ended:
            obs[k], info = self._reset_one(k, None, {})
            resets = self._add_info(resets, info, k)
        _merge(infos, resets)
        infos["final_obs"] = final_obs
        infos["_final_obs"] = mask
        infos["final_info"] = final_info
        infos["_final_info"] = mask.copy()
        return infos

    def _columns(self, stepped: list[int], rows: np.ndarray) -> dict[str, Any]:
        """The step info of the stepped sub-envs (their rows of ``rows``, the step info rows of
        :meth:`TractorAvoidEnv.advance`) as typed columns with ``_key`` masks (rows of sub-envs
        reset in this step hold zeros and mask False, as Gymnasium's vector envs do)."""
        n = self.num_envs
        out: dict[str, Any] = {}
        if not stepped:
            return out
        every = len(stepped) == n
        if every:
            mat = rows
            mask = np.ones(n, dtype=bool)
        else:
            mat = np.zeros_like(rows)
            mat[stepped] = rows[stepped]
            mask = np.zeros(n, dtype=bool)
            mask[stepped] = True
        for key, dtype, off, width in _COLUMNS:
            if key in STEP_INFO_ARRAYS:
                col = mat[:, off:off + width].copy()
            elif dtype is np.float64:
                col = mat[:, off].copy()
            else:
                col = mat[:, off].astype(dtype)
            out[key] = col
            out[f"_{key}"] = mask.copy()
        return out

    # ------------------------------------------------------------------------------- misc
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_lists"] = None  # typed lists do not pickle: rebuilt from the sub-envs
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self._started:  # the sub-envs' state came back as copies: move them in again
            for k, env in enumerate(self.envs):
                env.adopt_state(self._sv[k], self._tv[k], self._ev[k])
            self._build_lists()

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call method (or read attribute) ``name`` of every sub-env (as Gymnasium's vector envs
        do), e.g. ``call("rich_info")``, ``call("split_hash", "test")``."""
        out = []
        for env in self.envs:
            attr = getattr(env, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        self._sync_sub_envs(strict=False)
        return tuple(out)

    def _sync_sub_envs(self, strict: bool) -> None:
        """Take in what happened to the sub-envs behind the batched step's back (the ones whose
        :meth:`TractorAvoidEnv.watch` flag is set; none: one numpy call).

        - a reset (``call("reset", ...)``, ``envs.envs[k].reset(...)``: its ``resets`` count
          moved): the new episode's arrays become the batch's rows, and the old episode's ended /
          autoreset flags are dropped;
        - steps (``call("step", ...)``, ``envs.envs[k].step(...)``): the arrays they may have
          replaced (new random blocks, a grown series buffer) are read again, so the compiled loop
          never reads a stale one.

        A sub-env whose episode a step outside ended keeps its flag, and ``strict`` (before a
        step) raises for it (the batch did not see that end: reset it first).
        ``sim.sweep_every_step`` needs nothing here: it lives in the state (``S_FORCE``)."""
        moved = self._moved
        if self._lists is None or not moved.any():
            return
        auto, done = self._autoreset, self._done
        for k in np.flatnonzero(moved).tolist():
            env = self.envs[k]
            if env.resets != self._bound_resets[k]:
                self._bind(k)
                auto[k] = False
                done[k] = False
                continue
            self._read_arrays(k)
            self._free[k] = False
            if env.episode_ended and not (auto[k] or done[k]):
                if strict:
                    raise RuntimeError(
                        f"sub-env {k}'s episode was ended by a step outside the vector env "
                        f"(envs.envs[{k}].step or call('step', ...)): reset it first "
                        "(call('reset', ...) or reset())"
                    )
                continue
            moved[k] = False

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Attribute ``name`` of every sub-env."""
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values: Any) -> None:
        """Set attribute ``name`` of every sub-env (a list/tuple: one value per sub-env)."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr {name}: need num_envs = {self.num_envs} values")
        for env, v in zip(self.envs, values, strict=True):
            setattr(env, name, v)
        self._sync_sub_envs(strict=False)

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode (use render_mode='rgb_array')")
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
