"""TractorAvoid-v0: track a planned obstacle-avoidance path with a tractor (floor 5).

See :class:`TractorAvoidEnv` for the full contract and ``docs/env.md`` for the same in prose.
The env is a thin Gymnasium adapter over named parts: :mod:`~tractor_gym.envs.config` (the
config dict and its typed form), :mod:`~tractor_gym.envs.actions` (action mapping),
:mod:`~tractor_gym.envs.simulator` (vehicle, collision world, truth projection),
:mod:`~tractor_gym.envs.observation` (observation layout), :mod:`~tractor_gym.envs.rewards`
(reward terms, episode end) and :mod:`~tractor_gym.envs.metrics` (episode record).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tractor_gym import generator
from tractor_gym import step_kernel as sk
from tractor_gym.conditions import CONDITIONS_VERSION, REALISM_FIELDS
from tractor_gym.envs.actions import ActionMapper, parse_action
from tractor_gym.envs.config import (
    SPACE_KEYS,
    EnvConfig,
    default_config,
    merge_config,
    unknown_key,
    validate_config,
)
from tractor_gym.envs.metrics import ArrayBundle, EpisodeRecorder
from tractor_gym.envs.observation import (
    CURVATURE_GRID_M,
    OBSERVATION_FIELDS,
    ObservationEncoder,
    observation_fields,
)
from tractor_gym.envs.plan_store import make_plan_store
from tractor_gym.envs.rewards import REWARD_TERMS, TERMINATIONS, EpisodeRules
from tractor_gym.envs.scenarios import (
    ScenarioEntry,
    ScenarioSource,
    episode_conditions,
    episode_realism,
    is_field,
    key_json,
    nominal_realism,
)
from tractor_gym.envs.simulator import EpisodeSimulator, episode_pack
from tractor_gym.geometry import ReferencePath

__all__ = [
    "ENV_REVISION",
    "NOMINAL_FIELDS",
    "OBSERVATION_FIELDS",
    "STEP_INFO_ARRAYS",
    "STEP_INFO_FLAGS",
    "STEP_INFO_INTS",
    "STEP_INFO_KEYS",
    "STEP_INFO_LAYOUT",
    "STEP_INFO_WIDTH",
    "TERMINATIONS",
    "ActionMapper",
    "ArrayBundle",
    "EnvConfig",
    "TractorAvoidEnv",
    "default_config",
    "step_info",
    "validate_config",
]

#: the vehicle's data-sheet values given at reset as ``nominal_<name>`` (the slip bias is not one)
NOMINAL_FIELDS = tuple(k for k in REALISM_FIELDS if k != "slip_bias_rad")
#: revision of TractorAvoid-v0's results (see the Version History); part of split_hash
ENV_REVISION = 2

# The agent's reference is extended straight past its end by the longest look-ahead plus this
# many wheelbases, so pure pursuit and the curvature look-ahead stay defined at the goal.
_EXTENSION_WHEELBASES = 2.0
# The longest look-ahead the extension must serve, in wheelbases, when the action is not a
# look-ahead (steering) or its range is shorter: the default range's upper end.
_MIN_LOOKAHEAD_WHEELBASES = 4.0
# Sampling step (m) of a plan attribute that is a curve (has .sample()) but not a ReferencePath.
_SAMPLE_STEP_M = 0.05
_RESET_OPTIONS = ("config", "split", "index", "scenario")

#: keys of the step info, in the order of :meth:`TractorAvoidEnv.advance`'s values (the flags
#: ``collision``, ``collision_boundary``, ``is_success``, ``action_clipped`` are Python bools)
STEP_INFO_KEYS: tuple[str, ...] = (
    "t_s", "true_pose", "true_lateral_error", "true_heading_error", "sensed_pose", "speed_mps",
    "steer_rad", "steer_cmd_rad", "target_speed_mps", "lookahead_m", "lookahead_point",
    "progress", "min_clearance_m", "collision", "cost", "collision_time_s",
    "collision_boundary", "collision_index", "is_success", "reward_progress", "reward_lateral",
    "reward_time", "reward_comfort", "reward_collision", "reward_off_path", "reward_success",
    "action_clipped", "termination_code",
)
#: the step-info keys that are flags (Python bool in the scalar info, bool columns batched)
STEP_INFO_FLAGS = frozenset(("collision", "collision_boundary", "is_success", "action_clipped"))
#: the step-info keys that are integers (np.int64)
STEP_INFO_INTS = frozenset(("collision_index", "termination_code"))
#: the step-info keys that are fixed-shape float arrays, with their length
STEP_INFO_ARRAYS = {"true_pose": 3, "sensed_pose": 3, "lookahead_point": 2}
#: (key, first column, width) of each step-info value in the float64 row of
#: :meth:`TractorAvoidEnv.advance` (flags 0/1, integers exact in float64)
STEP_INFO_LAYOUT: tuple[tuple[str, int, int], ...] = tuple(
    (key, sum(STEP_INFO_ARRAYS.get(k, 1) for k in STEP_INFO_KEYS[:j]), STEP_INFO_ARRAYS.get(key, 1))
    for j, key in enumerate(STEP_INFO_KEYS)
)
STEP_INFO_WIDTH = sum(width for _, _, width in STEP_INFO_LAYOUT)
# the compiled step writes the row (step_kernel.ROW_*) and the termination codes (C_*): the same
# layout, or the import fails here
_ROW_COLUMNS = {
    "t_s": sk.ROW_T, "true_pose": sk.ROW_TRUE_POSE, "true_lateral_error": sk.ROW_TRUE_LAT,
    "true_heading_error": sk.ROW_TRUE_HEADING, "sensed_pose": sk.ROW_SENSED_POSE,
    "speed_mps": sk.ROW_SPEED, "steer_rad": sk.ROW_STEER, "steer_cmd_rad": sk.ROW_STEER_CMD,
    "target_speed_mps": sk.ROW_TARGET_SPEED, "lookahead_m": sk.ROW_LOOKAHEAD,
    "lookahead_point": sk.ROW_LOOKAHEAD_POINT, "progress": sk.ROW_PROGRESS,
    "min_clearance_m": sk.ROW_CLEARANCE, "collision": sk.ROW_COLLISION, "cost": sk.ROW_COST,
    "collision_time_s": sk.ROW_COLLISION_T, "collision_boundary": sk.ROW_BOUNDARY,
    "collision_index": sk.ROW_COLLISION_INDEX, "is_success": sk.ROW_SUCCESS,
    **{f"reward_{t}": sk.ROW_REWARDS + j for j, t in enumerate(REWARD_TERMS)},
    "action_clipped": sk.ROW_CLIPPED, "termination_code": sk.ROW_TERMINATION,
}
if (
    [(k, off) for k, off, _ in STEP_INFO_LAYOUT] != list(_ROW_COLUMNS.items())
    or STEP_INFO_WIDTH != sk.ROW_WIDTH
    or len(REWARD_TERMS) != sk.ROW_CLIPPED - sk.ROW_REWARDS
    or TERMINATIONS != ("", "success", "end_failed", "collision", "boundary", "off_path",
                        "time_limit")
):
    raise RuntimeError("STEP_INFO_LAYOUT, REWARD_TERMS or TERMINATIONS and the compiled step's "
                       "row (step_kernel.ROW_*, C_*) must change together")


def _step_info_source() -> str:
    """The source of :func:`step_info`: one dict display, each key's expression at its column of
    :data:`STEP_INFO_LAYOUT` (a dict display is the fastest way to build the dict; the generated
    function's bytecode is that of the written-out one it replaced, so deriving the columns from
    the layout costs nothing per step)."""
    items = []
    for key, off, width in STEP_INFO_LAYOUT:
        if key in STEP_INFO_ARRAYS:
            expr = f"row[{off}:{off + width}]"
        elif key in STEP_INFO_FLAGS:
            expr = f"v[{off}] != 0.0"
        elif key in STEP_INFO_INTS:  # the shared np.int64 of a small value, else a new one
            expr = f"I64[v[{off}]] if v[{off}] in I64 else i64(v[{off}])"
        else:
            expr = f"f[{off}]"
        items.append(f"        {key!r}: {expr},\n")
    return (
        "def step_info(row: np.ndarray) -> dict[str, Any]:\n"
        "    f = list(row)  # np.float64 scalars\n"
        "    v = row.tolist()\n"
        "    i64 = np.int64\n"
        "    return {\n" + "".join(items) + "    }\n"
    )


# np.int64 scalars of the small integers (termination codes, obstacle indices) by their float:
# immutable, so one instance serves every step (np.int64(float) costs ~0.5 us, a lookup ~30 ns)
_SMALL_INT64 = {float(k): np.int64(k) for k in range(-1, 256)}


def _make_step_info() -> Any:
    namespace: dict[str, Any] = {"np": np, "Any": Any, "I64": _SMALL_INT64}
    exec(compile(_step_info_source(), f"<{__name__}.step_info>", "exec"), namespace)  # our own constants only
    fn = namespace["step_info"]
    fn.__module__ = __name__
    fn.__doc__ = """The scalar env's step info from a row of :meth:`TractorAvoidEnv.advance`
    (:data:`STEP_INFO_LAYOUT`): np.float64 scalars, Python bools for the flags, np.int64 for the
    integers, float64 arrays (views of the row, which is the step's own), keys in
    :data:`STEP_INFO_KEYS` order. Generated from the layout (:func:`_step_info_source`);
    tests/test_vector_native.py checks it against the layout."""
    return fn


step_info = _make_step_info()


def _as_reference(obj: Any, name: str) -> ReferencePath:
    """A ReferencePath from a plan attribute (ReferencePath, or anything with .sample())."""
    if isinstance(obj, ReferencePath):
        return obj
    for attr in ("reference", "path"):
        inner = getattr(obj, attr, None)
        if isinstance(inner, ReferencePath):
            return inner
    if hasattr(obj, "sample"):
        smp = obj.sample(_SAMPLE_STEP_M)
        pts = np.asarray(smp.points, dtype=float)
        return ReferencePath.from_samples(pts[:, 0], pts[:, 1], smp.heading, smp.curvature)
    raise ValueError(f"plan.{name} cannot be used as a reference path: {type(obj).__name__}")


def _agent_reference(kind: str, plan: Any, scen: Any, true_ref: ReferencePath) -> ReferencePath:
    """The agent's reference of config ``reference``: the verified path, the initial
    (shortest-tangent) path or the straight track."""
    if kind == "minsnap":
        return true_ref
    if kind == "initial":
        return _as_reference(plan.initial, "initial")
    track = getattr(plan, "track", None)
    return track if isinstance(track, ReferencePath) else scen.track.path(CURVATURE_GRID_M)


def _windows_on(
    agent: ReferencePath, true_ref: ReferencePath, windows: tuple[tuple[float, float], ...]
) -> tuple[tuple[float, float], ...]:
    """Detour windows given in the verified path's arc length, mapped onto ``agent``."""
    if agent is true_ref:
        return windows
    wins = []
    for a, b in windows:
        ax, ay, _ = true_ref.pose_at(a)
        bx, by, _ = true_ref.pose_at(b)
        sa = agent.project(ax, ay).s
        sb = agent.project(bx, by).s
        wins.append((float(min(sa, sb)), float(max(sa, sb))))
    return tuple(wins)


# ==================================================================================================
# the environment
# ==================================================================================================
class TractorAvoidEnv(gym.Env):
    r"""Track a verified obstacle-avoidance path with a tractor: choose the pure-pursuit look-ahead
    distance and the speed (or steer directly) under actuator lag, dead time, slip and GNSS noise.

    ## Description

    A field-work job (after Zhao et al., *An obstacle avoidance path planner for an autonomous
    tractor using the minimum snap algorithm*): drive the work track A -> B with a rigidly mounted
    implement while an obstacle blocks it. The planner (Obstacle Feature Circles, a shortest-
    tangent initial detour, a minimum-snap smoothing QP, verified against the vehicle's
    curvature limit and the obstacles) gives the reference path; the agent decides how to follow
    it. The vehicle is a rear-axle kinematic bicycle with steering dead time, first-order lag
    and rate limit, a speed lag and acceleration limit, side slip (bias + bounded random walk)
    and Gauss-Markov GNSS/heading noise, simulated at ``physics_hz``; the agent acts at
    ``control_hz``. Under the default realism ``"field"`` every scenario has its own conditions
    (slip bias and walk, dead time, steering lag and rate limit, RTK sigma and drift time) and
    working speed, drawn by :func:`tractor_gym.conditions.draw_conditions` from ``(split,
    index)`` over the vehicle file's ``realistic`` preset; ``"realistic"`` and ``"ideal"`` are
    the vehicle file's fixed presets. Lateral error does not depend on speed in
    a purely kinematic model; with these effects short look-aheads oscillate as speed grows and
    long ones cut corners, so the look-ahead and the speed both matter.

    Scenarios come from :mod:`tractor_gym.generator` (splits ``train``/``val``/``test``) or from
    a file, mapping or shipped name (``reset(options={"scenario": ...})``).

    ## Action Space

    ``Box(-1, 1, (2,), float32)``, mapped linearly to physical commands (see
    :class:`ActionMapper`, ``env.unwrapped.action_mapper`` and ``info["action_ranges"]``):

    | action_type | index 0                                       | index 1                      |
    |-------------|-----------------------------------------------|------------------------------|
    | pursuit     | look-ahead [0.2, 4.0] x wheelbase (m)          | target speed [0.3, 2.0] x nominal (m/s), clipped to the vehicle's limits |
    | steering    | steering command [-max_steer, +max_steer] (rad)| target speed, as above       |

    In pursuit mode the env runs pure pursuit (paper eq. 23, Euclidean goal point, actual chord)
    on the agent's reference, extended straight past its end. In both modes the steering
    command is computed from the *sensed* state at the start of the control step and held for
    ``physics_hz / control_hz`` substeps. Non-finite actions raise ``ValueError``; components
    outside [-1, 1] are clipped and counted (``info["action_clipped"]``).

    ## Observation Space

    ``Box(low, high, (29,), float32)`` for the default config, every field clipped to its bound;
    all from sensed data (the true pose is never observed). Errors are measured against the
    agent's reference (config ``reference``) at the sensed rear-axle pose.

    | index | field            | meaning (normalisation)                                   | range   |
    |-------|------------------|-----------------------------------------------------------|---------|
    | 0     | lateral_error    | signed lateral error, left +, / max_lateral_error_m       | [-1, 1] |
    | 1     | heading_error    | heading - path heading, / (pi/2)                          | [-1, 1] |
    | 2     | speed            | speed / vehicle max speed                                 | [0, 1]  |
    | 3     | steer            | steering angle / max_steer                                | [-1, 1] |
    | 4     | steer_cmd        | steering command of the last step / max_steer             | [-1, 1] |
    | 5-6   | last_action      | the previous (clipped) action                             | [-1, 1] |
    | 7-13  | curvature_<d>L   | reference curvature x R_min at d = 0, .5, 1, 2, 3, 4, 6 wheelbases ahead | [-1, 1] |
    | 14-25 | obstacle<i>_*    | nearest 3 obstacles (by gap to their enclosing circle): dx, dy of the centre in the vehicle frame / (10 wheelbases), radius / (10 wheelbases), present (1 if within 10 wheelbases) | dx, dy [-1, 1]; radius, present [0, 1] |
    | 26    | detour_start     | distance along the reference to the next detour window's start / (10 wheelbases); 0 inside a window | [0, 1] |
    | 27    | detour_end       | distance to that window's end / (10 wheelbases); 1 after the last window | [0, 1] |
    | 28    | progress         | arc length / reference length                             | [0, 1]  |

    ## Rewards

    A sum of named terms, reported in ``info["rewards"]`` (signed), weights in
    ``config["reward"]`` (magnitudes): ``progress`` (+weight x progress / length along the
    verified path: the whole track is worth ``weight``), ``lateral`` (-weight x |e| /
    lateral_scale_m x metres travelled / length: per metre, so crawling does not pay; the whole
    track costs weight x mean |e| / scale), ``time`` (-weight x dt / nominal duration),
    ``comfort`` (-weight x |change of the steering command| / max_steer), ``collision``
    (-weight, once), ``off_path`` (-weight, once), ``success`` (+weight at the end if the
    success rule holds).

    ## Starting State

    Rear axle at the track start A with the track heading, steering straight, at the scenario's
    nominal speed; sensor errors drawn from their stationary distribution. The slip/noise stream
    is ``np.random.default_rng(generator.noise_seed(split, index))`` (the same for every agent on
    a scenario); for user scenarios it derives from the reset seed.

    ## Episode End

    ``terminated``: the end of the track is reached (true arc length on the verified path >=
    length - end_tolerance_m), a collision (body or implement touching an obstacle's true shape,
    checked at every physics substep) when ``collision_terminal``, touching the field boundary,
    or |true lateral error| > max_lateral_error_m. ``truncated``: time > time_limit_factor x
    nominal duration (``time_limit_factor`` > 1.0), the only time limit: the id is registered
    without ``max_episode_steps``. Every end gives ``info["episode_metrics"]``;
    :meth:`episode_metrics` gives them to users who cut episodes with their own limit. Success =
    end reached, no collision, mean speed >= success_min_speed_ratio x nominal.

    ## Info

    Flat dicts of numpy scalars and fixed-shape arrays, the same keys every step (0, -1 or ``""``
    where no value exists); ``episode_metrics`` (a dict, at the end) is the one exception. The rich
    objects are attributes (``scenario``, ``reference``, ``detour_windows``, ``strata``,
    ``action_mapper``) and :meth:`rich_info`. See ``docs/env.md``.

    ## Arguments

    ``gym.make("TractorAvoid-v0", config={...}, render_mode=None|"human"|"rgb_array",
    plan_store=None|DIR|False)``; see :meth:`default_config` for every key and ``docs/env.md``
    (``plan_store``: plans kept on disk, :mod:`tractor_gym.envs.plan_store`; None reads
    ``$TRACTOR_GYM_PLAN_STORE``). ``gym.make_vec("TractorAvoid-v0", num_envs=N)`` gives the
    batched :class:`~tractor_gym.envs.vector.TractorAvoidVectorEnv` on this step. Scenario selection is explicit:
    ``reset(options={"index": i})`` or ``options={"scenario": "test/17"}``; any integer seed is
    valid on every split and seeds ``np_random``; a seeded reset without an index selects
    scenario ``seed % N`` of a bounded split (unseeded resets cycle; ``train`` draws from
    ``np_random``). Other options: ``{"split": ..., "scenario": path|mapping|name, "config":
    {...}}``.

    ## Version History

    The id stays ``TractorAvoid-v0`` while the package is pre-1.0 (it is the id users were
    given); a change that alters results raises :data:`ENV_REVISION`, which
    :meth:`split_hash` includes with the result-relevant config (``docs/env.md``, Versioning).

    * revision 1: initial version (realism ``realistic`` by default).
    * revision 2 (2026-12-15): realism ``"field"`` is the default: each scenario carries its own
      actuator, slip and RTK conditions and working speed, ``conditions.draw_conditions(split,
      index)`` (``realistic`` and ``ideal`` stay); the reset info gains the vehicle's nominal
      (data-sheet) parameters ``nominal_*``, ``physics_dt_s``, ``control_dt_s`` and the true
      conditions ``true_*`` (also in ``episode_metrics``); :meth:`split_hash` adds
      ``env_revision`` and, under ``field``, ``conditions_version``; misspelt vehicle or realism
      presets raise at construction; any seed is valid on every split (``seed % N``), with
      explicit ``options={"index": i}``; flat, batchable info (rich objects via
      :meth:`rich_info`); no external ``TimeLimit``; :meth:`episode_metrics`.
    """


    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    # ------------------------------------------------------------------------------- construction
    def __init__(
        self,
        config: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        plan_store: str | Path | bool | None = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.config = self._merged(self.default_config(), config or {})
        self.env_config = EnvConfig.from_valid(self.config)
        self._split: str = self.config["split"]
        self._next_index: dict[str, int] = {s: 0 for s in generator.SPLITS}
        self.scenarios = ScenarioSource(make_plan_store(plan_store, ENV_REVISION))

        names, low, high = observation_fields(self.config["observation"])
        self.observation_fields: tuple[str, ...] = tuple(names)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._renderer: Any = None
        self._episode_ready = False
        self._done = False
        #: episodes started (completed resets): tells a batched env's rebinding from its re-read
        self.resets = 0
        self._watch: tuple[np.ndarray, int] | None = None  # see watch()
        self._final_metrics: dict[str, Any] = {}
        self.action_mapper: ActionMapper | None = None
        # the episode's rich objects (see rich_info), set at every reset
        self.scenario: Any = None
        self.reference: ArrayBundle | None = None
        self.detour_windows: tuple[tuple[float, float], ...] = ()
        self.strata: dict[str, str] = {}
        self.conditions: Any = None
        self.realism: Any = None

    @staticmethod
    def default_config() -> dict[str, Any]:
        """A fresh copy of the default configuration (highway-env style)."""
        return default_config()

    @staticmethod
    def _merged(base: dict, over: Mapping) -> dict:
        cfg = merge_config(base, over)
        validate_config(cfg)
        return cfg

    def configure(self, config: Mapping[str, Any]) -> None:
        """Merge ``config`` into the current configuration (takes effect at the next reset)."""
        new = self._merged(self.config, config)
        for key in SPACE_KEYS:
            if key_json(new[key]) != key_json(self.config[key]):
                raise ValueError(
                    f"config {key} cannot change after construction (it would change the "
                    f"spaces): {self.config[key]!r} -> {new[key]!r}; make a new env instead"
                )
        self.config = new
        self.env_config = EnvConfig.from_valid(new)
        self._split = new["split"]

    # ------------------------------------------------------------------------------- scenarios
    def _select(self, seed: int | None, options: Mapping[str, Any]) -> tuple[
        ScenarioEntry, np.random.Generator, str | None, int | None, str
    ]:
        """(entry, noise stream, split, index, scenario id) chosen by the reset arguments."""
        split: str | None = self._split
        index: int | None = None
        scen_spec = options.get("scenario")
        if isinstance(scen_spec, str) and "/" in scen_spec and not Path(scen_spec).suffix:
            sp, _, ix = scen_spec.partition("/")
            if sp in generator.SPLITS and ix.isdigit():
                split, index, scen_spec = sp, int(ix), None
        if scen_spec is not None:
            entry, scen_name = self.scenarios.user(
                scen_spec, self.config["vehicle"], self.env_config.planner_config(),
                self.config["plan_cache_size"],
            )
            if seed is not None:
                noise_rng = np.random.default_rng(seed)
            else:
                noise_rng = np.random.default_rng(int(self.np_random.integers(0, 2**63 - 1)))
            return entry, noise_rng, None, None, f"user/{scen_name}"
        assert split is not None
        size = generator.split_size(split)
        name = "scenario id index"
        if index is None and "index" in options:
            index, name = options["index"], "options['index']"
        if index is None:
            name = "index"
            if size is None:
                index = self.draw_train_index()
            elif seed is not None:
                index = int(seed) % size  # a seed is a seed: any seed maps to a scenario
            else:
                index = self._next_index[split]
        index = generator.check_index(split, index, name)
        if size is not None:
            self._next_index[split] = (index + 1) % size
        entry = self.scenarios.generated(
            split, index, self.config["vehicle"], self.env_config.planner_config(),
            self.config["plan_cache_size"],
        )
        noise_rng = np.random.default_rng(generator.noise_seed(split, index))
        scenario_id = str(entry.scenario.metadata.get("scenario_id", f"{split}/{index}"))
        return entry, noise_rng, split, index, scenario_id

    def draw_train_index(self) -> int:
        """A ``train`` index from ``np_random``: in [0, train_pool_size) when set, else in
        [0, 2^31 - 1)."""
        pool = self.config["train_pool_size"]
        return int(self.np_random.integers(0, 2**31 - 1 if pool is None else pool))

    # ------------------------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = {} if options is None else options
        if not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a dict, got {options!r}")
        for key in options:
            if key not in _RESET_OPTIONS:
                raise unknown_key(key, _RESET_OPTIONS, "options.")
        if "config" in options:
            self.configure(options["config"])
        if "split" in options:
            sp = options["split"]
            if sp not in generator.SPLITS:
                generator.split_size(sp)  # raises with a suggestion
            self._split = sp
        entry, noise_rng, split, index, scenario_id = self._select(seed, options)
        self._setup_episode(entry, noise_rng, split, index)
        self._split_of_episode = split
        self._index_of_episode = index
        self._scenario_id = scenario_id
        obs = self._observe()
        info = self._reset_info(entry, split, index, scenario_id)
        self.resets += 1
        if self._watch is not None:
            self._watch[0][self._watch[1]] = True
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _setup_episode(
        self,
        entry: ScenarioEntry,
        noise_rng: np.random.Generator,
        split: str | None,
        index: int | None,
    ) -> None:
        """Build the episode's parts: conditions, paths, simulator, encoder, reward, recorder."""
        cfg = self.env_config
        scen, plan, params = entry.scenario, entry.plan, entry.params
        self._entry = entry
        self.params = params
        L = params.wheelbase_m
        physics_dt = 1.0 / cfg.physics_hz
        # field conditions: a pure function of (split, index); under "field" they set the
        # actuators, slip, RTK noise and the job's working speed (the scenario's speed)
        field = is_field(cfg.realism)
        self.conditions = episode_conditions(split, index) if field else None
        self.realism = episode_realism(cfg.realism, entry.presets, self.conditions, physics_dt)
        self.nominal_realism = nominal_realism(entry.presets)
        if self.conditions is not None:
            v_job = min(self.conditions.nominal_speed_mps, params.max_speed_mps)
            scen = dataclasses.replace(scen, speed=v_job)
        self.scenario = scen
        self.nominal_speed_mps = v_nom = float(scen.speed)
        self.action_mapper = ActionMapper.from_vehicle(
            params, v_nom, cfg.action_type, self.config["action"]
        )
        self._pursuit = cfg.action_type == "pursuit"
        max_lat = cfg.max_lateral_error(L)

        # paths (the verified min-snap path: truth; the agent's reference), detour windows
        # and the observation encoder: pure functions of the entry and the config, built once
        # per entry and shared by every episode (and sub-env) on it
        true_ref = _as_reference(plan.reference, "reference")
        la_max = _MIN_LOOKAHEAD_WHEELBASES * L
        if self._pursuit:
            la_max = max(self.action_mapper.first_high, la_max)
        dkey = (cfg.reference, la_max, repr(cfg.observation), max_lat)
        derived = entry.derived.get(dkey)
        if derived is None:
            derived = entry.derived[dkey] = self._derived(entry, scen, true_ref, la_max, max_lat)
        agent, agent_ext, _, self._windows_agent, self._encoder, env_arrays, pack = derived
        self._agent_ref = agent
        x0, y0 = map(float, scen.track.start)
        h0 = float(scen.track.start_heading())
        self.sim = EpisodeSimulator(
            params,
            self.realism,
            entry.world,
            true_ref,
            agent_ext,
            (x0, y0, h0),
            min(v_nom, params.max_speed_mps),
            cfg.physics_hz,
            cfg.control_hz,
            cfg.collision_terminal,
            noise_rng,
            env_arrays,
            pack,
        )
        sim = self.sim

        # nominal duration, time limit, reward
        self._true_len = true_ref.length
        self._t_nominal = self._true_len / v_nom
        self._rules = EpisodeRules(
            cfg, self._true_len, max_lat, sim.control_dt_s, v_nom, self._t_nominal,
            params.max_steer_rad,
        )
        self._t_limit = self._rules.time_limit_s

        # episode state: the compiled step's array (step_kernel.E_*: last command and action,
        # the recorder's counters, the constants of the pursuit, the rules, the observation)
        self._done = False
        ev = self._ev = np.zeros(sk.N_ENV)
        ev[sk.E_PURSUIT] = 1.0 if self._pursuit else 0.0
        ev[sk.E_WHEELBASE] = L
        ev[sk.E_MAX_STEER] = params.max_steer_rad
        ev[sk.E_MAX_SPEED] = params.max_speed_mps
        ev[sk.E_RULES:sk.E_OBS] = self._rules.params
        ev[sk.E_OBS:] = self._encoder.params
        st = sim.tractor.state
        tp = sim.initial_truth
        self.recorder = EpisodeRecorder(
            sim.pose,
            tp.lateral_error,
            tp.heading_error(st.heading_rad),
            st.steer_rad,
            # the detour windows on the verified path, as the step kernel gets them
            sk.in_windows(tp.s, env_arrays[-1]),
            sim.clearance_m,
            ev,
        )
        self._episode_ready = True

    def _derived(
        self, entry: ScenarioEntry, scen: Any, true_ref: ReferencePath, la_max: float,
        max_lat: float,
    ) -> tuple[ReferencePath, ReferencePath, tuple, tuple, ObservationEncoder, tuple, tuple]:
        """(agent reference, its extension, detour windows on the verified path and on the agent
        reference, observation encoder, the compiled step's arrays of the encoder and the
        windows, the simulator's pack of them all) of an entry under this config: they live as
        long as the entry does in the scenario cache."""
        cfg, plan, L = self.env_config, entry.plan, entry.params.wheelbase_m
        agent = _agent_reference(cfg.reference, plan, scen, true_ref)
        agent_ext = agent.extended(la_max + _EXTENSION_WHEELBASES * L)
        # detour windows: in the verified path's arc length, mapped onto the agent's reference
        windows_true = tuple((float(a), float(b)) for a, b in plan.detour_windows)
        windows_agent = _windows_on(agent, true_ref, windows_true)
        circles = [
            (
                float(o.enclosing_circle.center[0]),
                float(o.enclosing_circle.center[1]),
                float(o.enclosing_circle.radius),
            )
            for o in scen.obstacles
        ]
        encoder = ObservationEncoder(
            cfg.observation, entry.params, max_lat, agent_ext, agent.length, windows_agent,
            circles,
        )
        env_arrays = (*encoder.step_arrays(),
                      np.array(windows_true, dtype=np.float64).reshape(-1, 2))
        pack = episode_pack(entry.world, true_ref, agent_ext, env_arrays)
        return agent, agent_ext, windows_true, windows_agent, encoder, env_arrays, pack

    def _reset_info(self, entry: ScenarioEntry, split: str | None, index: int | None, sid: str) -> dict:
        """Flat reset info: numpy scalars (``np.str_`` for names) and fixed-shape arrays; the
        same keys for every scenario (``""`` / -1 where a generated-only value is absent)."""
        scen = self.scenario
        try:
            strata = generator.strata(scen)
        except ValueError:
            strata = {}
        self.strata = strata
        ref = self._agent_ref
        self.reference = ArrayBundle(
            {k: np.array(getattr(ref, k)) for k in ("x", "y", "heading", "curvature", "s")}
        )
        self.detour_windows = self._windows_agent
        m = self.sim.measurement
        am = self.action_mapper
        info: dict[str, Any] = {
            "scenario_id": np.str_(sid),
            "split": np.str_(split or ""),
            "index": np.int64(-1 if index is None else index),
            **{f"strata_{k}": np.str_(strata.get(k, "")) for k in generator.STRATA_KEYS},
            "reference_kind": np.str_(self.config["reference"]),
            "reference_length_m": np.float64(ref.length),
            "n_detour_windows": np.int64(len(self._windows_agent)),
            "plan_status": np.str_(entry.plan.status),
            "plan_attempts": np.int64(entry.attempts),
            "vehicle": np.str_(self.params.name),
            "wheelbase_m": np.float64(self.params.wheelbase_m),
            "max_steer_rad": np.float64(self.params.max_steer_rad),
            "nominal_speed_mps": np.float64(self.nominal_speed_mps),
            "action_type": np.str_(am.kind),
            # physical value of action -1 / +1 per component: (look-ahead m | steering rad, m/s)
            "action_physical_low": np.array([am.first_low, am.speed_low_mps]),
            "action_physical_high": np.array([am.first_high, am.speed_high_mps]),
            "sensed_pose": np.array([m.x_m, m.y_m, m.heading_rad]),
            "time_limit_s": np.float64(self._t_limit),
            **self._nominal_info(),
            **self._true_conditions_info(),
        }
        return info

    def rich_info(self) -> dict[str, Any]:
        """The episode's rich objects, kept out of the batchable info: ``scenario`` (the
        :class:`~tractor_gym.scenario.Scenario`, at the job's speed), ``reference`` (ArrayBundle
        of the agent reference's ``x, y, heading, curvature, s``), ``detour_windows`` (tuple of
        ``(s0, s1)`` on it), ``action_ranges`` (dict of physical ranges), ``strata`` (dict;
        ``{}`` for user scenarios). Also attributes of the env of the same names."""
        if not self._episode_ready:
            raise RuntimeError("call reset() before rich_info()")
        return {
            "scenario": self.scenario,
            "reference": self.reference,
            "detour_windows": self.detour_windows,
            "action_ranges": self.action_mapper.ranges,
            "strata": dict(self.strata),
        }

    def _nominal_info(self) -> dict[str, Any]:
        """The vehicle's nominal (data-sheet) parameters and the step sizes, flat numpy floats:
        what a model-based agent may know. Never the episode's conditions."""
        nom = self.nominal_realism
        out = {f"nominal_{k}": np.float64(getattr(nom, k)) for k in NOMINAL_FIELDS}
        out["physics_dt_s"] = np.float64(self.sim.physics_dt_s)
        out["control_dt_s"] = np.float64(self.sim.control_dt_s)
        return out

    def _true_conditions_info(self) -> dict[str, Any]:
        """The episode's true conditions (the realism in force), flat ``true_*`` numpy floats;
        ``FieldConditions.from_flat`` rebuilds them with ``nominal_speed_mps``."""
        r = self.realism
        return {f"true_{k}": np.float64(getattr(r, k)) for k in REALISM_FIELDS}

    # ------------------------------------------------------------------------------- helpers
    def _observe(self) -> np.ndarray:
        ev = self._ev
        return self._encoder.encode(self.sim.measurement, self.sim.sensed,
                                    float(ev[sk.E_STEER_CMD]), ev[sk.E_A0:sk.E_A1 + 1].tolist())

    # ------------------------------------------------------------------------------- step
    def step(self, action: Any):
        obs, reward, terminated, truncated, row = self.advance(action)
        info = step_info(row)
        if terminated or truncated:
            info["episode_metrics"] = dict(self._final_metrics)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def advance(self, action: Any) -> tuple[np.ndarray, float, bool, bool, np.ndarray]:
        """:meth:`step` without building the info dict: (observation, reward, terminated,
        truncated, the step info as one float64 row laid out as :data:`STEP_INFO_LAYOUT`;
        :func:`step_info` makes the dict of it). The one step of
        the scalar env and of every sub-env of :class:`~tractor_gym.envs.vector.TractorAvoidVectorEnv`;
        at the episode's end :meth:`episode_metrics` returns the metrics."""
        if not self._episode_ready:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended: call reset() before step()")
        a0, a1, clipped = parse_action(action)
        first, v_cmd = self.action_mapper.map_unit(a0, a1)
        rec = self.recorder
        sim = self.sim
        obs, row, reward, terminated, truncated = sim.env_step(
            self._ev, rec.series_buffer(), first, v_cmd, a0, a1, clipped
        )
        if self._watch is not None:
            self._watch[0][self._watch[1]] = True
        if terminated or truncated:
            self.end_episode(row)
        return obs, reward, terminated, truncated, row

    def watch(self, flags: np.ndarray, k: int) -> None:
        """From now on every completed reset and step sets ``flags[k]`` (a batched env's notice of
        what happened to its sub-env ``k`` behind its back: ``call("step", ...)``,
        ``envs.envs[k].reset(...)``)."""
        self._watch = (flags, int(k))

    @property
    def episode_ended(self) -> bool:
        """Whether the current episode has ended (a step needs a reset first)."""
        return self._done

    def end_episode(self, row: np.ndarray) -> None:
        """Close the episode that the step with step-info ``row`` ended (its metrics); for
        :meth:`advance` and a batched env that ran the compiled step itself."""
        self._done = True
        code = int(row[sk.ROW_TERMINATION])
        self._final_metrics = self._metrics(
            TERMINATIONS[code], self._ev[sk.E_REACHED_END] != 0.0, row[sk.ROW_SUCCESS] != 0.0,
        )

    def adopt_state(self, sv_out: np.ndarray, tv_out: np.ndarray, ev_out: np.ndarray) -> None:
        """Move the episode's state arrays (simulator ``S_*``, vehicle ``T_*``, env ``E_*``) into
        ``sv_out``, ``tv_out`` and ``ev_out`` (rows of a batched env's arrays) and keep them
        there until the next reset: the same episode, stored elsewhere."""
        self.sim.adopt_state(sv_out, tv_out)
        ev_out[:] = self._ev
        self._ev = ev_out
        self.recorder.adopt_state(ev_out)

    def holds_state(self, sv: np.ndarray, tv: np.ndarray, ev: np.ndarray) -> bool:
        """Whether the episode's state arrays are stored in ``sv``, ``tv`` and ``ev`` (the same
        memory; see :meth:`adopt_state`)."""
        sim = getattr(self, "sim", None)
        return sim is not None and (
            self._ev.ctypes.data == ev.ctypes.data and sim.holds_state(sv, tv)
        )

    @property
    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays the compiled step reads now besides the state: the simulator's
        (:attr:`EpisodeSimulator.kernel_arrays`) and the recorder's series buffer."""
        return (*self.sim.kernel_arrays, self.recorder.series_array)

    @property
    def action_ranges(self) -> tuple[float, float, float, float]:
        """(first low, first high, speed low m/s, speed high m/s) of the episode's action
        mapper (:meth:`ActionMapper.map_unit`)."""
        m = self.action_mapper
        return m.first_low, m.first_high, m.speed_low_mps, m.speed_high_mps

    def _metrics(self, termination: str, reached_end: bool, success: bool) -> dict[str, Any]:
        sim = self.sim
        out = self.recorder.metrics(
            termination=termination,
            reached_end=reached_end,
            success=success,
            duration_s=sim.time_s,
            steps=sim.steps,
            nominal_speed_mps=self.nominal_speed_mps,
            nominal_duration_s=self._t_nominal,
            track_length_m=float(self._entry.scenario.track.length),
            reference_length_m=self._true_len,
            scenario_id=self._scenario_id,
            trajectory=self.env_config.record_trajectory,
        )
        out.update({k: float(v) for k, v in self._true_conditions_info().items()})
        return out

    def episode_metrics(self) -> dict[str, Any]:
        """The episode's metrics: those of ``info["episode_metrics"]`` once the env ended the
        episode; before that (e.g. a user's own, shorter ``TimeLimit`` cut it) the same keys
        for the episode so far, with ``termination = "not_ended"`` and ``success = False``."""
        if not self._episode_ready:
            raise RuntimeError("call reset() before episode_metrics()")
        if self._done:
            return dict(self._final_metrics)
        if self.sim.steps == 0:
            raise RuntimeError("episode_metrics() needs at least one step")
        # the last step's "end reached" (step_kernel.episode_end, in the kernel's step)
        return self._metrics("not_ended", self._ev[sk.E_REACHED_END] != 0.0, False)

    # ------------------------------------------------------------------------------- misc
    @property
    def split(self) -> str:
        """The split of the next generated scenario (config ``split`` or ``options["split"]``)."""
        return self._split

    def next_index(self, split: str) -> int:
        """The index an unseeded reset on bounded ``split`` would select (cycling)."""
        return self._next_index[split]

    @property
    def episode_key(self) -> tuple[str, int] | None:
        """(split, index) of the episode's generated scenario; None for a user scenario or
        before the first reset."""
        split = getattr(self, "_split_of_episode", None)
        index = getattr(self, "_index_of_episode", None)
        return None if split is None or index is None else (split, index)

    @property
    def redraw_stats(self) -> dict[str, int]:
        """Redraws of infeasible generated scenarios, by stratum."""
        return self.scenarios.redraw_stats

    @property
    def redraw_total(self) -> int:
        return self.scenarios.redraw_total

    def split_hash(self, split: str) -> str:
        """Content hash of a bounded split for this env's vehicle and result-relevant config."""
        vspec = self.config["vehicle"]
        name = vspec if isinstance(vspec, str) else str(vspec.get("base", "df2204"))
        extra = {
            k: v
            for k, v in self.config.items()
            if k not in ("split", "plan_cache_size", "record_trajectory")
        }
        extra = json.loads(key_json(extra))
        extra["env_id"] = "TractorAvoid-v0"
        extra["env_revision"] = ENV_REVISION
        if is_field(self.config["realism"]):
            extra["conditions_version"] = CONDITIONS_VERSION
        return generator.split_hash(split, name, extra)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'You can specify the render_mode at initialization, e.g. gym.make("TractorAvoid-v0", '
                'render_mode="rgb_array")'
            )
            return None
        if not self._episode_ready:
            raise RuntimeError("call reset() before render()")
        from tractor_gym.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, fps=self.metadata["render_fps"])
        return self._renderer.render(self._render_state())

    def _render_state(self) -> dict[str, Any]:
        e, sim, rec = self._entry, self.sim, self.recorder
        return {
            "key": id(e),
            "scenario": e.scenario,
            "plan": e.plan,
            "params": self.params,
            "reference": self._agent_ref,
            "true_reference": sim.true_ref,
            "pose": sim.pose,
            "trajectory": (rec.column(sk.H_X).tolist(), rec.column(sk.H_Y).tolist()),
            "lookahead_point": (
                (float(self._ev[sk.E_GX]), float(self._ev[sk.E_GY]))
                if self._pursuit and sim.steps else None
            ),
            "t_s": sim.time_s,
            "speed_mps": sim.measurement.speed_mps,
            "lateral_error_m": float(rec.column(sk.H_LAT)[-1]),
            "collisions": rec.collisions,
            "title": self._scenario_id,
        }

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        # keep only the current scenario's cache entry (plans can be large)
        state["scenarios"] = self.scenarios.keep_only(getattr(self, "_entry", None))
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
