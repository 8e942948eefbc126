"""TractorAvoid-v0 scenarios and their verified plans, cached per env instance.

:class:`ScenarioSource` turns a generated ``(split, index)`` or a user scenario (file, mapping,
shipped name, :class:`~tractor_gym.scenario.Scenario`) into a :class:`ScenarioEntry`: the
scenario, its plan, its collision world and the vehicle. Generated scenarios the planner cannot
solve are redrawn (``attempt`` 1, 2, ...) and counted by stratum.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_gym import generator
from tractor_gym.collision import CollisionWorld
from tractor_gym.conditions import FieldConditions, draw_conditions
from tractor_gym.envs.plan_store import PlanRecord, PlanStore, scenario_sha
from tractor_gym.scenario import (
    Scenario,
    builtin_scenario_path,
    load_scenario,
    scenario_from_mapping,
)
from tractor_gym.utils import canonical_json, did_you_mean
from tractor_gym.vehicle import Realism, VehicleParams, load_vehicle, realism_from

__all__ = [
    "REALISM_MODES",
    "ScenarioEntry",
    "ScenarioSource",
    "episode_conditions",
    "episode_realism",
    "is_field",
    "key_json",
    "nominal_realism",
    "realism_base",
]

#: the env's realism presets: ``field`` (per-scenario conditions over the vehicle's
#: ``realistic`` preset, the default) and the vehicle file's ``ideal`` and ``realistic``
REALISM_MODES = ("field", "ideal", "realistic")

CLEARANCE_RANGE_M = 10.0  # min_clearance_m is capped here (CollisionWorld.clearance_range_m)
_MAX_REDRAWS = 50  # draws of a generated scenario before giving up on a feasible plan
_FILE_CACHE_SIZE = 32  # scenario files kept parsed


def key_json(obj: Any) -> str:
    """Canonical JSON of a config value (cache keys, config comparisons)."""
    return canonical_json(obj, nonfinite="keep")


def realism_base(spec: str | Mapping | Realism) -> str | None:
    """The preset a realism config names (a string, or a mapping's ``base``, default
    ``realistic``); None for a :class:`Realism` instance."""
    if isinstance(spec, Realism):
        return None
    if isinstance(spec, Mapping):
        return str(spec.get("base", "realistic"))
    return str(spec)


def is_field(spec: str | Mapping | Realism) -> bool:
    """True if the realism config is ``"field"`` or a mapping with ``base: field``."""
    return realism_base(spec) == "field"


def check_realism(spec: Any, presets: Mapping[str, Realism], physics_dt_s: float) -> None:
    """ValueError (naming ``realism`` and the value, with did-you-mean) for a realism config that
    is not a mode of :data:`REALISM_MODES`, a :class:`Realism`, or a mapping over one of them."""
    base = realism_base(spec)
    if base is not None and base not in REALISM_MODES:
        where = "realism" if isinstance(spec, str) else "realism.base"
        raise ValueError(
            f"config {where} must be one of {list(REALISM_MODES)}, got {base!r}"
            f"{did_you_mean(base, REALISM_MODES, cutoff=0.0)}"
        )
    try:
        episode_realism(spec, presets, None, physics_dt_s).validate(physics_dt_s)
    except ValueError as exc:
        raise ValueError(f"config {exc}") from None


def episode_conditions(split: str | None, index: int | None) -> FieldConditions | None:
    """The field conditions of a generated scenario (None for a user scenario)."""
    if split is None or index is None:
        return None
    return draw_conditions(split, index)


def episode_realism(
    spec: str | Mapping | Realism,
    presets: Mapping[str, Realism],
    conditions: FieldConditions | None,
    physics_dt_s: float,
) -> Realism:
    """The realism of one episode: under ``field`` the scenario's conditions laid over the
    vehicle's ``realistic`` preset (the preset itself when there are none: user scenarios),
    then a mapping's overrides; otherwise :func:`tractor_gym.vehicle.realism_from`."""
    if not is_field(spec):
        return realism_from(spec, presets)
    base = presets["realistic"]
    if conditions is not None:
        base = conditions.realism(base, physics_dt_s)
    else:  # the preset, its dead time rounded to whole physics steps as the conditions' are
        steps = round(base.dead_time_s / physics_dt_s)
        base = dataclasses.replace(base, dead_time_s=steps * physics_dt_s)
    if isinstance(spec, str):
        return base
    over = {k: v for k, v in dict(spec).items() if k != "base"}
    return Realism.from_mapping(over, base=base, where="realism")


def nominal_realism(presets: Mapping[str, Realism]) -> Realism:
    """The vehicle's nominal (data-sheet) actuator and sensor parameters: its ``realistic``
    preset, whatever the realism of the episode."""
    return presets["realistic"]


@dataclass
class ScenarioEntry:
    """A scenario with its verified plan, collision world and vehicle (``attempts``: redraws)."""

    scenario: Scenario
    plan: Any
    world: CollisionWorld
    params: VehicleParams
    presets: dict[str, Realism]
    attempts: int
    #: what the env derives from the entry under a config (paths, windows, encoder), by key
    derived: dict[tuple, Any] = dataclasses.field(default_factory=dict)


class ScenarioSource:
    """Scenarios and plans behind an LRU cache of ``cache_size`` entries (picklable)."""

    def __init__(self, store: PlanStore | None = None) -> None:
        #: the on-disk plan store consulted before planning a generated scenario (or None)
        self.store = store
        self._cache: OrderedDict[tuple, ScenarioEntry] = OrderedDict()
        self._vehicles: dict[str, tuple[VehicleParams, dict[str, Realism]]] = {}
        self._files: dict[tuple[str, int], Scenario] = {}
        self.redraw_stats: dict[str, int] = {}
        self.redraw_total = 0

    def keep_only(self, entry: ScenarioEntry | None) -> ScenarioSource:
        """A shallow copy whose cache holds only ``entry`` (for pickling: plans can be large)."""
        out = ScenarioSource.__new__(ScenarioSource)
        out.__dict__.update(self.__dict__)
        out._cache = OrderedDict((k, v) for k, v in self._cache.items() if v is entry)
        return out

    def _vehicle(self, spec: str | Mapping) -> tuple[VehicleParams, dict[str, Realism]]:
        key = key_json(spec)
        hit = self._vehicles.get(key)
        if hit is None:
            hit = self._vehicles[key] = load_vehicle(spec)
        return hit

    def _get(self, key: tuple) -> ScenarioEntry | None:
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
        return hit

    def _put(self, key: tuple, entry: ScenarioEntry, cache_size: int) -> None:
        self._cache[key] = entry
        self._cache.move_to_end(key)
        while len(self._cache) > cache_size:
            self._cache.popitem(last=False)

    def _build(self, scenario: Scenario, pcfg: Any) -> tuple[Any, ScenarioEntry | None]:
        from tractor_gym.planning.planner import plan as make_plan

        result = make_plan(scenario, None, pcfg)
        if result.status != "ok":
            return result, None
        return result, self._entry(scenario, result)

    def _entry(self, scenario: Scenario, result: Any) -> ScenarioEntry:
        params, presets = self._vehicle(scenario.vehicle)
        world = CollisionWorld(scenario, params, scenario.work_width, CLEARANCE_RANGE_M)
        return ScenarioEntry(scenario, result, world, params, presets, 0)

    def _count_redraw(self, stratum: str) -> None:
        self.redraw_stats[stratum] = self.redraw_stats.get(stratum, 0) + 1
        self.redraw_total += 1

    def _draw(self, split: str, index: int, vspec: str | Mapping, attempt: int) -> Scenario:
        base = vspec if isinstance(vspec, str) else str(vspec.get("base", "df2204"))
        scen = generator.generate(split, index, base, attempt)
        return scen if isinstance(vspec, str) else scen.with_vehicle(vspec)

    def _stored(
        self, split: str, index: int, vspec: str | Mapping, pkey: str
    ) -> ScenarioEntry | None:
        """The entry from the plan store, if it holds a record whose scenario is the one the
        generator gives now (else None: planned as if there were no store)."""
        assert self.store is not None
        rec = self.store.load(split, index, vspec, pkey)
        if rec is None:
            return None
        scen = self._draw(split, index, vspec, rec.attempt)
        if scenario_sha(scen) != rec.scenario_sha:
            self.store.hits -= 1
            self.store.misses += 1
            return None
        for stratum in rec.redraws:
            self._count_redraw(stratum)
        entry = self._entry(scen, rec.plan)
        entry.attempts = rec.attempt
        return entry

    def generated(
        self, split: str, index: int, vspec: str | Mapping, pcfg: Any, cache_size: int
    ) -> ScenarioEntry:
        """Scenario ``index`` of ``split`` for vehicle ``vspec``, planned with ``pcfg``."""
        pkey = repr(pcfg)
        key = ("gen", split, index, key_json(vspec), pkey)
        hit = self._get(key)
        if hit is not None:
            return hit
        if self.store is not None:
            entry = self._stored(split, index, vspec, pkey)
            if entry is not None:
                self._put(key, entry, cache_size)
                return entry
        redraws: list[str] = []
        for attempt in range(_MAX_REDRAWS):
            scen = self._draw(split, index, vspec, attempt)
            result, entry = self._build(scen, pcfg)
            if entry is not None:
                entry.attempts = attempt
                self._put(key, entry, cache_size)
                if self.store is not None:
                    rec = PlanRecord(split, int(index), attempt, tuple(redraws),
                                     scenario_sha(scen), result)
                    self.store.save(rec, vspec, pkey)
                return entry
            try:
                stratum = "|".join(f"{k}={v}" for k, v in generator.strata(scen).items())
            except ValueError:
                stratum = "unknown"
            redraws.append(stratum)
            self._count_redraw(stratum)
        raise RuntimeError(
            f"scenario {split}/{index}: the planner found no feasible plan in {_MAX_REDRAWS} "
            f"draws (last reason: {getattr(result, 'reason', '?')})"
        )

    def _load_file(self, path: Path) -> Scenario:
        """load_scenario with a small cache keyed by (resolved path, mtime)."""
        try:
            key = (str(path.resolve()), path.stat().st_mtime_ns)
        except OSError:
            return load_scenario(path)  # raises the scenario module's ValueError
        hit = self._files.get(key)
        if hit is None:
            hit = load_scenario(path)
            if len(self._files) >= _FILE_CACHE_SIZE:
                self._files.pop(next(iter(self._files)))
            self._files[key] = hit
        return hit

    def user(
        self, spec: Any, vspec: str | Mapping, pcfg: Any, cache_size: int
    ) -> tuple[ScenarioEntry, str]:
        """(entry, scenario name) of a user scenario (path, mapping, Scenario, shipped name)."""
        if isinstance(spec, Scenario):
            scen = spec
        elif isinstance(spec, Mapping):
            scen = scenario_from_mapping(spec)
        elif isinstance(spec, (str, Path)):
            text = str(spec)
            p = Path(text)
            if not (p.suffix.lower() in (".yaml", ".yml", ".json") or p.is_file()):
                p = builtin_scenario_path(text)
            scen = self._load_file(p)
        else:
            raise ValueError(
                f"options['scenario'] must be a path, a mapping, a Scenario, a shipped name or "
                f"an id like 'test/17', got {spec!r}"
            )
        if key_json(scen.vehicle) != key_json(vspec):
            scen = scen.with_vehicle(vspec)
        key = ("user", key_json(scen.to_dict()), repr(pcfg))
        hit = self._get(key)
        if hit is not None:
            return hit, scen.name
        result, entry = self._build(scen, pcfg)
        if entry is None:
            raise ValueError(
                f"scenario {scen.name!r} is infeasible for the planner: "
                f"{getattr(result, 'reason', 'no reason given')}"
            )
        self._put(key, entry, cache_size)
        return entry, scen.name
