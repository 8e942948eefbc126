"""Leaderboard episode records: the score rule's per-episode values, ``episodes.jsonl`` /
``episodes.csv`` I/O, and what resume and shard merging match records on (floor 7)."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.evaluation.episodes import TIMING_FIELDS, episode_key, is_error, plain
from tractor_gym.limits import read_json_file
from tractor_gym.utils import atomic_write_text

__all__ = [
    "CONTINUOUS_METRICS",
    "STRATA_KEYS",
    "STRATUM_ORDER",
    "SUCCESS_MIN_SPEED_RATIO",
    "count_duplicates",
    "current_records",
    "episode_collision",
    "episode_success",
    "episode_values",
    "merge_shards",
    "read_records",
    "record_key",
    "stratum_levels",
    "write_csv",
]

SUCCESS_MIN_SPEED_RATIO = 0.95  # score 2.0 (1.0: 0.8, which let agents drive 15-20 % slow)

#: Continuous summary metrics -> the episode-metric keys they are read from (first present).
CONTINUOUS_METRICS: dict[str, tuple[str, ...]] = {
    "lateral_rmse_cm": ("lateral_rmse_cm",),
    "lateral_mean_cm": ("lateral_mean_cm",),
    "lateral_max_cm": ("lateral_max_cm",),
    "lateral_p95_cm": ("lateral_p95_cm",),
    "detour_lateral_rmse_cm": ("detour_lateral_rmse_cm",),
    "detour_lateral_mean_cm": ("detour_lateral_mean_cm",),
    "detour_lateral_max_cm": ("detour_lateral_max_cm",),
    "detour_lateral_p95_cm": ("detour_lateral_p95_cm",),
    "heading_error_rad": ("heading_rms_rad", "heading_error_rms_rad"),
    "heading_error_max_rad": ("heading_max_rad", "heading_error_max_rad"),
    "mean_speed_mps": ("mean_speed_mps",),
    "time_to_complete_s": ("duration_s",),  # episodes that reached the end only
    "min_clearance_m": ("min_clearance_m",),
    "extra_distance_m": ("extra_distance_m",),
    "steering_effort": ("steering_effort_rps", "steering_effort"),
    "compute_ms_per_step": (),  # the record's own timing field
}
STRATA_KEYS = ("n_obstacles", "placement", "size", "shape", "difficulty")
STRATUM_ORDER = {
    "n_obstacles": ("1", "2", "3"),
    "placement": ("centre", "offset", "edge", "boundary"),
    "size": ("pole", "small", "medium", "large"),
    "shape": ("circle", "polygon"),
    "difficulty": ("easy", "medium", "hard"),
}


def stratum_levels(key: str, labels: Iterable[str]) -> list[str]:
    """The levels of stratum ``key`` present in ``labels``: the known ones in their order, then
    any others sorted."""
    known = STRATUM_ORDER.get(key, ())
    present = set(labels)
    return [v for v in known if v in present] + sorted(present - set(known))


def episode_collision(m: Mapping[str, Any]) -> bool:
    return bool(m.get("collision")) or int(m.get("collisions") or 0) > 0


def episode_success(m: Mapping[str, Any]) -> bool:
    """Score rule 2.0: end reached, no collision, mean speed >= 0.95 x the scenario's nominal
    speed (``metrics["nominal_speed_mps"]``: under ``field`` conditions the drawn working speed);
    slowing down for the detour stays possible within the mean."""
    nominal = m.get("nominal_speed_mps")
    speed = m.get("mean_speed_mps")
    if nominal is None or speed is None:
        return False
    return (
        bool(m.get("reached_end"))
        and not episode_collision(m)
        and m.get("termination") not in ("off_path", "boundary", "collision")
        and float(speed) >= SUCCESS_MIN_SPEED_RATIO * float(nominal) - 1e-12
    )


def episode_values(rec: Mapping[str, Any]) -> dict[str, float]:
    """Every per-episode value the summary uses (NaN where undefined)."""
    m = rec.get("metrics") or {}
    out: dict[str, float] = {
        "collision_rate": float(episode_collision(m)),
        "success_rate": float(episode_success(m)),
    }
    for name, keys in CONTINUOUS_METRICS.items():
        if name == "compute_ms_per_step":
            v = rec.get("compute_ms_per_step")
        elif name == "time_to_complete_s" and not m.get("reached_end"):
            v = None
        else:
            v = next((m[k] for k in keys if m.get(k) is not None), None)
        out[name] = float(v) if v is not None else math.nan
    return out


def read_records(path: str | Path, repair: bool = False) -> list[dict[str, Any]]:
    """Records of an ``episodes.jsonl``. An unterminated last line (an interrupted write) is
    ignored if it is not valid JSON; with ``repair`` the file is rewritten (atomically) so that
    it ends with a complete line. Any other invalid line raises ValueError."""
    path = Path(path)
    if not path.is_file():
        return []
    text = path.read_text()
    lines = text.split("\n")
    tail = lines.pop()  # "" when the file ends with a newline
    recs: list[dict[str, Any]] = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            recs.append(json.loads(line))
        except json.JSONDecodeError:
            raise ValueError(f"{path}: line {i + 1} is not valid JSON") from None
    if tail.strip():
        try:
            recs.append(json.loads(tail))
        except json.JSONDecodeError:
            pass  # the episode being written when the run was interrupted
        if repair:
            atomic_write_text(path, "".join(json.dumps(r, allow_nan=False) + "\n" for r in recs))
    return recs


def record_key(rec: Mapping[str, Any]) -> tuple:
    """What a resumed run matches a stored record on: the episode and the agent, config and
    split it was run with (a record of a changed agent is run again)."""
    return (
        *episode_key(rec),
        rec.get("agent_fingerprint"),
        rec.get("env_config_hash"),
        rec.get("split_hash"),
    )


def count_duplicates(records: Iterable[Mapping]) -> int:
    """How many records repeat an episode that already has a successful record (same
    :func:`record_key`): lines written twice, e.g. by two runners that both believed they owned
    the run. (A failed episode run again is a retry, not a duplicate.) They are never counted:
    :func:`current_records` keeps one record per episode."""
    ok: set[tuple] = set()
    dup = 0
    for r in records:
        k = record_key(r)
        dup += k in ok
        if not is_error(r):
            ok.add(k)
    return dup


def current_records(records: Sequence[Mapping], run_info: Mapping[str, Any]) -> list[dict]:
    """The records of this run (its agents' fingerprints and configs, its indices), one per
    episode (:func:`~baselines.evaluate.episode_key`; a repeated line never counts twice): the
    first successful record, else the last failed one."""
    keys = run_info["keys"]
    want = {
        (k["agent"], k["member"], k["agent_fingerprint"], k["env_config_hash"], k["split_hash"])
        for k in keys.values()
    }
    idx = set(int(i) for i in run_info["indices"])
    latest: dict[tuple, dict] = {}
    for r in records:
        k = (
            r["agent"],
            r.get("member", ""),
            r.get("agent_fingerprint"),
            r.get("env_config_hash"),
            r.get("split_hash"),
        )
        if k in want and int(r["index"]) in idx:
            e = episode_key(r)
            if e in latest and not is_error(latest[e]):
                continue  # the first success stays: a repeat (or a late failure) never counts
            latest[e] = dict(r)
    return [latest[k] for k in sorted(latest)]


CSV_FIRST = ("agent", "member", "agent_version", "uses_map", "split", "index", "scenario_id")


def write_csv(path: Path, records: Sequence[Mapping]) -> None:
    """``episodes.csv``: one row per record, metrics flattened, written atomically."""
    metric_keys: list[str] = []
    for r in records:
        for k in r.get("metrics") or {}:
            if k not in metric_keys:
                metric_keys.append(k)
    cols = [
        *CSV_FIRST,
        *(f"stratum_{k}" for k in STRATA_KEYS),
        "score_collision",
        "score_success",
        *metric_keys,
        "steps",
        "terminated",
        "truncated",
        "plan_status",
        *TIMING_FIELDS,
        "agent_fingerprint",
        "agent_params",
        "env_config_hash",
        "split_hash",
        "git_commit",
        "git_dirty",
        "tractor_gym_version",
    ]
    if any(is_error(r) for r in records):
        cols.append("error")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in records:
        m = r.get("metrics") or {}
        st = r.get("strata") or {}
        ev = episode_values(r)
        row = []
        for c in cols:
            if c.startswith("stratum_"):
                v = st.get(c[len("stratum_") :])
            elif c == "score_collision":
                v = int(ev["collision_rate"])
            elif c == "score_success":
                v = int(ev["success_rate"])
            elif c == "agent_params":
                v = json.dumps(r.get("agent_params"), sort_keys=True)
            elif c == "error":
                v = (r.get("error") or {}).get("message")
            elif is_error(r) and c in ("score_collision", "score_success"):
                v = None
            elif c in m and c not in CSV_FIRST:
                v = m[c]
            else:
                v = r.get(c)
            row.append("" if v is None else v)
        w.writerow(row)
    atomic_write_text(path, buf.getvalue())


def merge_shards(shard_dirs: Sequence[str | Path]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The records and run info of shard outputs (``--shard i/n`` runs) as one run: every
    shard's current records, one per episode (a repeated episode must match up to timings), the
    union of the indices and skipped agents. The shards must agree on split, vehicle, realism,
    agents, bootstrap and gallery. ``run_info["dropped_duplicates"]``: how many records were
    dropped as repeats (within a shard's file or across shards)."""
    infos = []
    records: list[dict] = []
    dropped = 0
    for d in shard_dirs:
        d = Path(d)
        if not (d / "run.json").is_file():
            raise ValueError(f"merge: {d} has no run.json (not a leaderboard output)")
        info = read_json_file(d / "run.json", "merge: run file", mapping=True)
        for f in ("keys", "indices"):
            if not isinstance(info.get(f), (dict, list)):
                raise ValueError(
                    f"merge: {d / 'run.json'} has no valid {f!r} (not a leaderboard run)"
                )
        infos.append(info)
        raw = read_records(d / "episodes.jsonl")
        cur = current_records(raw, info)
        dropped += count_duplicates(raw)
        records.extend(cur)
    base = infos[0]
    for d, info in zip(shard_dirs, infos):
        for f in ("split", "vehicle", "realism", "keys", "seed", "resamples", "gallery"):
            if plain(info.get(f)) != plain(base.get(f)):
                raise ValueError(
                    f"merge: {d} differs from {shard_dirs[0]} in {f!r}: "
                    f"{info.get(f)!r} vs {base.get(f)!r}"
                )
    seen: dict[tuple, dict] = {}
    for r in records:
        k = episode_key(r)
        if k in seen:
            a = {f: v for f, v in seen[k].items() if f not in TIMING_FIELDS}
            b = {f: v for f, v in r.items() if f not in TIMING_FIELDS}
            if a != b:
                raise ValueError(f"merge: conflicting records for {k}")
            dropped += 1
        seen[k] = r
    merged = [seen[k] for k in sorted(seen)]
    indices = sorted({int(i) for info in infos for i in info["indices"]})
    skipped: dict[str, str] = {}
    for info in infos:
        skipped.update(info.get("skipped") or {})
    return merged, dict(
        base, indices=indices, shard=None, skipped=skipped, dropped_duplicates=dropped
    )
