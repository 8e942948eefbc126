"""Scenario model and files (floor 3).

A scenario is one field-work job: the track A -> B the tractor must follow, the implement's working
width, which side is already worked, the obstacles, an optional field boundary, the vehicle and the
nominal speed. Scenarios read and write YAML and JSON; a track may come from a mission CSV with
columns ``x,y`` and optional ``heading,speed`` (the paper uploads its mission plan as CSV).

File schema (all lengths in m, speed in m/s)::

    name: paper                      # optional
    track: {start: [x, y], end: [x, y]}   # or {points: [[x, y], ...]} or {csv: mission.csv}
    work_width: 3.0                  # implement working width (default: the vehicle's implement)
    worked_side: left                # side already worked, relative to the driving direction
    safety_margin: 0.5               # OFC outer layer (default 0.5)
    obstacles:                       # default: none
      - circle: {center: [x, y], radius: r}
      - polygon: [[x, y], [x, y], [x, y], ...]
    boundary: [[x, y], ...]          # optional field polygon
    vehicle: df2204                  # preset name or a mapping (default df2204)
    speed: 1.0                       # nominal speed (default: the vehicle's nominal speed)

The full reference is ``docs/scenarios.md``. Every error names the field and the value; unknown
keys suggest the nearest valid one; input beyond a documented limit (:mod:`tractor_gym.limits`)
is refused before any work. Coordinates far from zero (projected coordinates such as UTM) are
translated to a local frame (``Scenario.origin``) so that float precision stays at the
micrometre level; ``to_dict`` writes them back in the file's frame.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tractor_gym.geometry import (
    Circle,
    ReferencePath,
    min_enclosing_circle,
    point_in_polygon,
    polygon_area,
    polygon_is_simple,
    wrap_angle,
)
from tractor_gym.limits import (
    LIMITS,
    LimitError,
    check_tree,
    excerpt,
    parse_json,
    parse_yaml,
    read_bounded,
)
from tractor_gym.utils import (  # to_plain: re-exported here
    atomic_write_text,
    did_you_mean,
    to_plain,
)

__all__ = [
    "Obstacle",
    "Scenario",
    "Track",
    "check_keys",
    "load_scenario",
    "scenario_from_mapping",
    "to_plain",
]

_TOP_KEYS = (
    "name",
    "track",
    "work_width",
    "worked_side",
    "safety_margin",
    "obstacles",
    "boundary",
    "vehicle",
    "speed",
    "metadata",
)
_REQUIRED = ("track", "worked_side")
DEFAULT_VEHICLE = "df2204"
LOCAL_FRAME_ABOVE_M = 1e5  # coordinates beyond this are moved to a local frame
MAX_TRACK_TURN_DEG = 90.0  # between consecutive track segments
MAX_SPEED_MPS = 20.0


def check_keys(mapping: Mapping, valid: Sequence[str], where: str) -> None:
    """Raise ValueError for keys not in ``valid``, suggesting the nearest valid key."""
    if not isinstance(mapping, Mapping):
        raise ValueError(
            f"{where} must be a mapping, got {type(mapping).__name__}: {_short(mapping)}"
        )
    for key in mapping:
        if key not in valid:
            long = not isinstance(key, str) or len(key) > 60
            hint = ("" if long else did_you_mean(key, valid, cutoff=0.5)) or (
                f"; valid keys: {sorted(valid)}"
            )
            raise ValueError(f"unknown key {where}.{_short(key) if long else key}{hint}")


def _number(
    value: Any,
    name: str,
    *,
    min_value: float | None = None,
    strict: bool = False,
    max_value: float | None = None,
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {_short(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {_short(value)}")
    if min_value is not None and (v <= min_value if strict else v < min_value):
        op = ">" if strict else ">="
        raise ValueError(f"{name} must be {op} {min_value}, got {v}")
    if max_value is not None and v > max_value:
        raise ValueError(f"{name} must be <= {max_value}, got {v}")
    return v


def _coord(value: Any, name: str) -> float:
    v = _number(value, name)
    if abs(v) > LIMITS.max_abs_coordinate_m:
        raise LimitError(f"{name} = {v!r}", "max_abs_coordinate_m")
    return v


def _point(value: Any, name: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
        raise ValueError(f"{name} must be a point [x, y], got {_short(value)}")
    return _coord(value[0], f"{name}[0]"), _coord(value[1], f"{name}[1]")


def _short(value: Any, n: int = 80) -> str:
    """A short printable repr of a value from a file (errors quote no more of it)."""
    text = repr(value) if not isinstance(value, (list, tuple, Mapping)) or len(value) < 50 else (
        f"<{type(value).__name__} of {len(value)}>"
    )
    return text if len(text) <= n else text[:n] + "..."


def _points(
    value: Any, name: str, min_points: int, max_points: int | None = None, limit: str = ""
) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise ValueError(f"{name} must be a list of [x, y] points, got {_short(value)}")
    if max_points is not None and len(value) > max_points:
        raise LimitError(f"{name}: {len(value)} points", limit)
    pts = np.array([_point(p, f"{name}[{i}]") for i, p in enumerate(value)], dtype=float)
    if len(pts) < min_points:
        raise ValueError(f"{name} needs at least {min_points} points, got {len(pts)}")
    return pts


# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Track:
    """The field-work track A -> B: a polyline (a straight track has two points), with optional
    per-point heading (rad) and speed (m/s) from a mission CSV."""

    points: np.ndarray
    heading: np.ndarray | None = None
    speed: np.ndarray | None = None

    @property
    def start(self) -> np.ndarray:
        return self.points[0]

    @property
    def end(self) -> np.ndarray:
        return self.points[-1]

    @property
    def is_straight(self) -> bool:
        return len(self.points) == 2

    def path(self, spacing_m: float = 0.25) -> ReferencePath:
        """The track as a :class:`ReferencePath` resampled every ``spacing_m``."""
        return ReferencePath.from_polyline(self.points, spacing_m)

    @property
    def length(self) -> float:
        return float(np.sum(np.hypot(*np.diff(self.points, axis=0).T)))

    def start_heading(self) -> float:
        d = self.points[1] - self.points[0]
        return math.atan2(d[1], d[0])

    def to_dict(self, offset: Sequence[float] | None = None) -> dict:
        """The file form; ``offset`` (m) is added to the points (a scenario's local frame)."""
        pts = self.points if offset is None else self.points + np.asarray(offset, dtype=float)
        if self.is_straight and self.heading is None and self.speed is None:
            return {"start": pts[0].tolist(), "end": pts[1].tolist()}
        out: dict[str, Any] = {"points": pts.tolist()}
        if self.heading is not None:
            out["heading"] = self.heading.tolist()
        if self.speed is not None:
            out["speed"] = self.speed.tolist()
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Track):
            return NotImplemented

        def same(a, b) -> bool:
            return (a is None and b is None) or (
                a is not None and b is not None and np.allclose(a, b, rtol=0, atol=1e-12)
            )

        return (
            same(self.points, other.points)
            and same(self.heading, other.heading)
            and same(self.speed, other.speed)
        )


def read_mission_csv(path: str | Path) -> Track:
    """Read a mission CSV (header row; columns ``x,y`` required, ``heading`` (rad) and ``speed``
    (m/s) optional; other columns are ignored)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"track.csv: file not found (or not a regular file): {str(path)!r}")
    text = read_bounded(path, "track.csv")  # a UTF-8 byte-order mark is dropped
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        cols = [c.strip() for c in (reader.fieldnames or [])]
    except csv.Error as exc:
        raise ValueError(f"track.csv {str(path)!r}: not a CSV file ({exc})") from None
    for need in ("x", "y"):
        if need not in cols:
            raise ValueError(
                f"track.csv {str(path)!r}: missing column {need!r} (header starts "
                f"{excerpt(','.join(cols))})"
            )
    rows = []
    try:
        for r in reader:
            if len(rows) >= LIMITS.max_track_points:
                raise LimitError(f"track.csv {str(path)!r}: more rows", "max_track_points")
            rows.append({(k or "").strip(): v for k, v in r.items()})
    except csv.Error as exc:
        raise ValueError(f"track.csv {str(path)!r} line {reader.line_num}: {exc}") from None

    def col(name: str, lo: float | None = None, hi: float | None = None) -> np.ndarray:
        vals = []
        for i, r in enumerate(rows):
            where = f"track.csv row {i + 2} column {name!r}"
            try:
                v = float(r[name])
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where}: not a number: {excerpt(r[name])}") from exc
            if not math.isfinite(v):
                raise ValueError(f"{where}: not finite: {excerpt(r[name])}")
            if name in ("x", "y") and abs(v) > LIMITS.max_abs_coordinate_m:
                raise LimitError(f"{where} = {v!r}", "max_abs_coordinate_m")
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                raise ValueError(f"{where}: must be in [{lo}, {hi}], got {v}")
            vals.append(v)
        return np.array(vals)

    pts = np.column_stack([col("x"), col("y")])
    if len(pts) < 2:
        raise ValueError(f"track.csv {str(path)!r}: needs at least 2 rows, got {len(pts)}")
    return Track(
        pts,
        col("heading") if "heading" in cols else None,
        col("speed", 0.0, MAX_SPEED_MPS) if "speed" in cols else None,
    )


def write_mission_csv(track: Track, path: str | Path) -> None:
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        cols = (
            ["x", "y"]
            + (["heading"] if track.heading is not None else [])
            + (["speed"] if track.speed is not None else [])
        )
        w.writerow(cols)
        for i, (x, y) in enumerate(track.points):
            row = [repr(float(x)), repr(float(y))]
            if track.heading is not None:
                row.append(repr(float(track.heading[i])))
            if track.speed is not None:
                row.append(repr(float(track.speed[i])))
            w.writerow(row)


#: Set to 1 to let a scenario file's ``track.csv`` name a file outside the scenario's folder
#: (the ``allow_outside_paths`` argument of :func:`load_scenario` does the same per call).
ALLOW_OUTSIDE_ENV = "TRACTOR_GYM_ALLOW_OUTSIDE_PATHS"


def _inside(p: Path, base_dir: Path, allow: bool | None) -> Path:
    """``p`` (relative: to ``base_dir``) when it resolves (symlinks followed) inside
    ``base_dir``, or when the user allows paths outside; else a ValueError naming the field."""
    import os

    if not p.is_absolute():
        p = base_dir / p
    if allow is None:
        allow = os.environ.get(ALLOW_OUTSIDE_ENV, "") not in ("", "0")
    if allow:
        return p
    real, root = p.resolve(), base_dir.resolve()
    if real != root and root not in real.parents:
        raise ValueError(
            f"track.csv {str(p)!r} is outside the scenario's folder {str(root)!r}: a scenario "
            f"file may only name files beside it (allow others with "
            f"load_scenario(..., allow_outside_paths=True) or {ALLOW_OUTSIDE_ENV}=1)"
        )
    return p


def _track_from(
    value: Any, base_dir: Path | None, allow_outside: bool | None = None
) -> tuple[Track, Any]:
    """The track as written (file frame) and a function naming point ``i`` in errors."""
    if not isinstance(value, Mapping):
        raise ValueError(
            f"track must be a mapping with start/end, points or csv, got {_short(value)}"
        )
    check_keys(value, ("start", "end", "points", "csv", "heading", "speed"), "track")
    if "csv" in value:
        if not isinstance(value["csv"], str) or not value["csv"]:
            raise ValueError(f"track.csv must be a file name, got {_short(value['csv'], 60)}")
        p = Path(value["csv"])
        if base_dir is not None:
            p = _inside(p, base_dir, allow_outside)
        return read_mission_csv(p), lambda i: f"track.csv row {i + 2}"
    if "points" in value:
        pts = _points(value["points"], "track.points", 2, LIMITS.max_track_points,
                      "max_track_points")
        heading = speed = None
        for nm in ("heading", "speed"):
            if nm in value:
                raw = value[nm]
                if not isinstance(raw, (list, tuple)) or len(raw) != len(pts):
                    n = len(raw) if isinstance(raw, (list, tuple)) else _short(raw)
                    raise ValueError(
                        f"track.{nm} must be a list with one value per point ({len(pts)}), got {n}"
                    )
        if "heading" in value:
            heading = np.array(
                [_number(v, f"track.heading[{i}]") for i, v in enumerate(value["heading"])]
            )
        if "speed" in value:
            speed = np.array(
                [
                    _number(v, f"track.speed[{i}]", min_value=0.0, max_value=MAX_SPEED_MPS)
                    for i, v in enumerate(value["speed"])
                ]
            )
        return Track(pts, heading, speed), lambda i: f"track.points[{i}]"
    for need in ("start", "end"):
        if need not in value:
            raise ValueError(f"missing key track.{need} (or give track.points / track.csv)")
    track = Track(
        np.array([_point(value["start"], "track.start"), _point(value["end"], "track.end")])
    )
    return track, lambda i: "track.start" if i == 0 else "track.end"


def _check_track(track: Track, label: Any) -> None:
    """Geometry rules of a track (in the local frame): no zero-length segment, 1 m to
    ``max_track_length_m`` long, turns of at most ``MAX_TRACK_TURN_DEG`` between segments, no
    self-crossing, and headings (if given) along the driving direction."""
    pts = track.points
    d = np.diff(pts, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    if np.any(seg < 1e-6):
        i = int(np.argmin(seg))
        raise ValueError(
            f"track has a zero-length segment at {label(i)} -> {label(i + 1)}: "
            f"{pts[i].tolist()}"
        )
    length = float(seg.sum())
    if length < 1.0:
        raise ValueError(f"track length must be >= 1 m, got {length}")
    if length > LIMITS.max_track_length_m:
        raise LimitError(f"track length {length:.1f} m", "max_track_length_m")
    seg_heading = np.arctan2(d[:, 1], d[:, 0])
    if len(seg) > 1:
        turn = np.abs(wrap_angle(np.diff(seg_heading)))
        i = int(np.argmax(turn))
        if turn[i] > math.radians(MAX_TRACK_TURN_DEG):
            raise ValueError(
                f"{label(i + 1)} {pts[i + 1].tolist()}: the track turns by "
                f"{math.degrees(turn[i]):.1f} deg there; at most {MAX_TRACK_TURN_DEG:g} deg "
                "between consecutive segments (a field-work track runs A -> B and does not "
                "turn back)"
            )
        if len(pts) > 3:
            import shapely

            if not shapely.LineString(pts).is_simple:
                raise ValueError("track crosses itself (the track must be a simple polyline)")
    if track.heading is not None:
        along = np.append(seg_heading, seg_heading[-1])  # point i: its outgoing segment
        off = np.abs(wrap_angle(track.heading - along))
        i = int(np.argmax(off))
        if off[i] > math.pi / 2:
            raise ValueError(
                f"{label(i)} heading {track.heading[i]:.6g} rad points against the driving "
                f"direction ({along[i]:.6g} rad, from this point to the next): headings are in "
                "rad, counter-clockwise from +x, along A -> B"
            )


# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Obstacle:
    """An obstacle's true shape: a circle (``center``, ``radius``) or a simple polygon
    (``vertices``, CCW after construction)."""

    kind: str
    center: tuple[float, float] | None = None
    radius: float | None = None
    vertices: np.ndarray | None = None

    @staticmethod
    def circle(center: Sequence[float], radius: float) -> Obstacle:
        return Obstacle("circle", (float(center[0]), float(center[1])), float(radius))

    @staticmethod
    def polygon(vertices: Sequence[Sequence[float]]) -> Obstacle:
        v = np.asarray(vertices, dtype=float)
        if polygon_area(v) < 0:
            v = v[::-1].copy()
        return Obstacle("polygon", vertices=v)

    @functools.cached_property
    def enclosing_circle(self) -> Circle:
        """Minimum circumscribed circle (the OFC's inner layer): exact (Welzl) for polygons;
        computed once per obstacle (the planner, the collision world and the env all read it)."""
        if self.kind == "circle":
            assert self.center is not None and self.radius is not None
            return Circle(self.center, self.radius)
        assert self.vertices is not None
        return min_enclosing_circle(self.vertices)

    def as_polygon(self, n: int = 24) -> np.ndarray:
        """Vertices (CCW): the polygon itself, or a circumscribed n-gon of the circle (it contains
        the circle, so collision checks on it are conservative)."""
        if self.kind == "polygon":
            assert self.vertices is not None
            return self.vertices
        assert self.center is not None and self.radius is not None
        t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        r = self.radius / math.cos(math.pi / n)
        return np.column_stack([self.center[0] + r * np.cos(t), self.center[1] + r * np.sin(t)])

    def distance_to_point(self, x: float, y: float) -> float:
        """Euclidean distance (m) from a point to the shape (0 inside)."""
        if self.kind == "circle":
            assert self.center is not None and self.radius is not None
            return max(0.0, math.hypot(x - self.center[0], y - self.center[1]) - self.radius)
        assert self.vertices is not None
        if point_in_polygon((x, y), self.vertices):
            return 0.0
        a = self.vertices
        b = np.roll(a, -1, axis=0)
        ab = b - a
        t = np.clip(
            ((x - a[:, 0]) * ab[:, 0] + (y - a[:, 1]) * ab[:, 1])
            / np.maximum((ab**2).sum(1), 1e-300),
            0.0,
            1.0,
        )
        px = a[:, 0] + t * ab[:, 0] - x
        py = a[:, 1] + t * ab[:, 1] - y
        return float(np.sqrt((px**2 + py**2).min()))

    def to_dict(self, offset: Sequence[float] | None = None) -> dict:
        """The file form; ``offset`` (m) is added to the coordinates (a local frame)."""
        ox, oy = (0.0, 0.0) if offset is None else (float(offset[0]), float(offset[1]))
        if self.kind == "circle":
            assert self.center is not None
            c = [self.center[0] + ox, self.center[1] + oy] if offset is not None else list(
                self.center
            )
            return {"circle": {"center": c, "radius": self.radius}}
        assert self.vertices is not None
        v = self.vertices if offset is None else self.vertices + np.array([ox, oy])
        return {"polygon": v.tolist()}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Obstacle):
            return NotImplemented
        return self.to_dict() == other.to_dict()


def _obstacle_from(value: Any, i: int, origin: np.ndarray) -> Obstacle:
    """Obstacle ``i`` of the file, moved to the local frame (``origin`` subtracted)."""
    where = f"obstacles[{i}]"
    if not isinstance(value, Mapping) or len(value) != 1:
        raise ValueError(
            f"{where} must be {{circle: {{center, radius}}}} or {{polygon: [...]}}, "
            f"got {_short(value)}"
        )
    check_keys(value, ("circle", "polygon"), where)
    if "circle" in value:
        c = value["circle"]
        check_keys(c, ("center", "radius"), f"{where}.circle")
        for need in ("center", "radius"):
            if need not in c:
                raise ValueError(f"missing key {where}.circle.{need}")
        center = np.array(_point(c["center"], f"{where}.circle.center")) - origin
        radius = _number(
            c["radius"], f"{where}.circle.radius", min_value=0.0, strict=True,
            max_value=LIMITS.max_extent_m,
        )
        return Obstacle.circle(center, radius)
    pts = _points(
        value["polygon"], f"{where}.polygon", 3, LIMITS.max_polygon_vertices,
        "max_polygon_vertices",
    ) - origin
    if not polygon_is_simple(pts):
        raise ValueError(
            f"{where}.polygon is not a simple polygon (self-intersecting, repeated "
            f"or collinear vertices): {pts.tolist()}"
        )
    return Obstacle.polygon(pts)


# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Scenario:
    """One obstacle-avoidance job. Build from a file with :func:`load_scenario` or a mapping with
    :func:`scenario_from_mapping`; both validate every field."""

    track: Track
    obstacles: tuple[Obstacle, ...]
    work_width: float
    worked_side: str
    vehicle: str | Mapping[str, Any]
    speed: float
    safety_margin: float = 0.5
    boundary: np.ndarray | None = None
    name: str = "scenario"
    metadata: Mapping[str, Any] = field(default_factory=dict)
    origin: tuple[float, float] = (0.0, 0.0)  # local frame: file coordinates = these + origin

    def to_dict(self) -> dict[str, Any]:
        """The file form (coordinates in the file's frame: local + ``origin``)."""
        off = self.origin if any(self.origin) else None
        out: dict[str, Any] = {
            "name": self.name,
            "track": self.track.to_dict(off),
            "work_width": self.work_width,
            "worked_side": self.worked_side,
            "safety_margin": self.safety_margin,
            "obstacles": [o.to_dict(off) for o in self.obstacles],
            "vehicle": self.vehicle if isinstance(self.vehicle, str) else dict(self.vehicle),
            "speed": self.speed,
        }
        if self.boundary is not None:
            b = self.boundary if off is None else self.boundary + np.asarray(off)
            out["boundary"] = b.tolist()
        if self.metadata:
            out["metadata"] = to_plain(self.metadata)
        return out

    def save(self, path: str | Path) -> Path:
        """Write YAML (``.yaml``/``.yml``) or JSON (``.json``), atomically."""
        path = Path(path)
        text = _dump(self.to_dict(), path.suffix.lower(), path)
        return atomic_write_text(path, text)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.to_dict() == other.to_dict() and self.track == other.track

    def with_vehicle(self, vehicle: str | Mapping[str, Any]) -> Scenario:
        d = self.to_dict()
        d["vehicle"] = vehicle
        return scenario_from_mapping(d)

    @property
    def work_direction(self) -> np.ndarray:
        d = self.track.end - self.track.start
        return d / np.linalg.norm(d)


def _dump(data: dict, suffix: str, path: Path) -> str:
    if suffix == ".json":
        return json.dumps(data, indent=2) + "\n"
    if suffix in (".yaml", ".yml"):
        import yaml

        return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    raise ValueError(f"scenario file must end in .yaml, .yml or .json, got {str(path)!r}")


def scenario_from_mapping(
    data: Mapping[str, Any],
    base_dir: str | Path | None = None,
    allow_outside_paths: bool | None = None,
) -> Scenario:
    """Validate a mapping (as read from YAML/JSON) and build a :class:`Scenario`.

    ``base_dir`` (the scenario file's folder) resolves a relative ``track.csv`` path, and the
    path may not leave it (symlinks followed) unless ``allow_outside_paths`` (None: the
    ``TRACTOR_GYM_ALLOW_OUTSIDE_PATHS`` environment variable) says so. Raises ``ValueError`` naming the field and
    the value for a missing or unknown key, a non-finite or out-of-range number, a self-intersecting
    polygon, an unknown vehicle, or an obstacle covering the start pose; a
    :class:`~tractor_gym.limits.LimitError` (a ValueError) for input beyond a documented limit.
    ``vehicle`` defaults to ``df2204``, ``speed`` to the vehicle's nominal speed, ``work_width`` to
    its implement's width and ``obstacles`` to none.
    """
    check_keys(data, _TOP_KEYS, "scenario")
    if data.get("metadata") is not None:
        check_tree(
            data["metadata"],
            "metadata",
            max_depth=LIMITS.max_nesting_depth,
            max_nodes=LIMITS.max_metadata_nodes,
            max_str_chars=LIMITS.max_metadata_bytes,
            nodes_limit="max_metadata_nodes",
        )
    if isinstance(data.get("obstacles"), (list, tuple)):
        _check_obstacle_counts(data["obstacles"])  # the specific limit before the generic one
    check_tree(data, "scenario", max_depth=LIMITS.max_nesting_depth, max_nodes=LIMITS.max_nodes)
    for need in _REQUIRED:
        if need not in data:
            raise ValueError(f"missing key scenario.{need}")
    file_track, label = _track_from(
        data["track"], Path(base_dir) if base_dir is not None else None, allow_outside_paths
    )
    origin = _local_origin(file_track.start)
    track = Track(file_track.points - origin, file_track.heading, file_track.speed)
    _check_track(track, label)
    obstacles_raw = data.get("obstacles") or []
    if not isinstance(obstacles_raw, (list, tuple)):
        raise ValueError(f"obstacles must be a list, got {_short(obstacles_raw)}")
    obstacles = tuple(_obstacle_from(o, i, origin) for i, o in enumerate(obstacles_raw))
    vehicle = data.get("vehicle", DEFAULT_VEHICLE)
    if not isinstance(vehicle, (str, Mapping)):
        raise ValueError(f"vehicle must be a preset name or a mapping, got {_short(vehicle)}")
    params = _load_vehicle(vehicle)
    work_width = _number(
        data.get("work_width", params.implement.width_m),
        "work_width",
        min_value=0.0,
        strict=True,
        max_value=100.0,
    )
    side = data["worked_side"]
    if side not in ("left", "right"):
        raise ValueError(f"worked_side must be 'left' or 'right', got {_short(side)}")
    safety = _number(data.get("safety_margin", 0.5), "safety_margin", min_value=0.0, max_value=10.0)
    speed = _number(
        data.get("speed", params.nominal_speed_mps),
        "speed",
        min_value=0.0,
        strict=True,
        max_value=MAX_SPEED_MPS,
    )
    boundary = None
    if data.get("boundary") is not None:
        boundary = _points(
            data["boundary"], "boundary", 3, LIMITS.max_boundary_vertices, "max_boundary_vertices"
        ) - origin
        if not polygon_is_simple(boundary):
            raise ValueError(f"boundary is not a simple polygon: {_short(boundary.tolist())}")
        if polygon_area(boundary) < 0:
            boundary = boundary[::-1].copy()
        for nm, p in (("start", track.start), ("end", track.end)):
            if not point_in_polygon(p, boundary):
                raise ValueError(f"track.{nm} {(p + origin).tolist()} lies outside the boundary")
    _check_extent(track, obstacles, boundary)
    name = data.get("name", "scenario")
    if not isinstance(name, str):
        raise ValueError(f"name must be a string, got {_short(name)}")
    metadata = data.get("metadata") or {}
    if not isinstance(metadata, Mapping):
        raise ValueError(f"metadata must be a mapping, got {_short(metadata)}")
    scen = Scenario(
        track,
        obstacles,
        work_width,
        side,
        vehicle if isinstance(vehicle, str) else dict(vehicle),
        speed,
        safety,
        boundary,
        name,
        dict(metadata),
        (float(origin[0]), float(origin[1])),
    )
    _check_start_clear(scen, params)
    return scen


def _local_origin(start: np.ndarray) -> np.ndarray:
    """(0, 0), or the track start rounded down to 1 m when the file's coordinates are large."""
    if float(np.abs(start).max()) <= LOCAL_FRAME_ABOVE_M:
        return np.zeros(2)
    return np.floor(start)


def _check_obstacle_counts(obstacles: Sequence[Any]) -> None:
    if len(obstacles) > LIMITS.max_obstacles:
        raise LimitError(f"obstacles: {len(obstacles)} obstacles", "max_obstacles")
    total = 0
    for o in obstacles:
        poly = o.get("polygon") if isinstance(o, Mapping) else None
        if isinstance(poly, (list, tuple)):
            total += len(poly)
    if total > LIMITS.max_total_polygon_vertices:
        raise LimitError(f"obstacles: {total} polygon vertices", "max_total_polygon_vertices")


def _check_extent(track: Track, obstacles: Sequence[Obstacle], boundary: np.ndarray | None) -> None:
    """Every point within ``max_extent_m`` of the track start (local frame)."""
    groups: list[tuple[str, np.ndarray]] = [("track", track.points)]
    for i, o in enumerate(obstacles):
        pts = o.vertices if o.vertices is not None else np.array([o.center], dtype=float)
        groups.append((f"obstacles[{i}]", pts))
    if boundary is not None:
        groups.append(("boundary", boundary))
    for where, pts in groups:
        dist = np.hypot(*(pts - track.start).T)
        if dist.max() > LIMITS.max_extent_m:
            raise LimitError(
                f"{where}: a point {dist.max():.0f} m from the track start", "max_extent_m"
            )


def _load_vehicle(spec: str | Mapping[str, Any]):
    try:
        return _preset_params(spec) if isinstance(spec, str) else _params_of(spec)
    except ValueError as exc:
        raise ValueError(f"vehicle: {exc}") from exc


def _params_of(spec: str | Mapping[str, Any]):
    from tractor_gym.vehicle import load_vehicle

    return load_vehicle(spec)[0]


@functools.lru_cache(maxsize=32)
def _preset_params(name: str):
    """A preset's VehicleParams (frozen), parsed once per process (errors are not cached)."""
    return _params_of(name)


def _check_start_clear(scen: Scenario, params: Any) -> None:
    """Raise if an obstacle covers the vehicle body or implement at the start pose."""
    from tractor_gym.geometry import transform_points

    x, y = map(float, scen.track.start)
    h = scen.track.start_heading()
    shapes = [params.body.polygon(), params.implement.polygon(scen.work_width)]
    # every footprint point lies within `reach` of the rear axle, every obstacle point within its
    # enclosing circle: an obstacle farther than that cannot overlap (the exact test is skipped)
    reach = max(float(np.hypot(sh[:, 0], sh[:, 1]).max()) for sh in shapes)
    for i, obs in enumerate(scen.obstacles):
        enc = obs.enclosing_circle
        if math.hypot(enc.center[0] - x, enc.center[1] - y) - enc.radius > reach + 1e-6:
            continue
        for shape in shapes:
            poly = transform_points(shape, x, y, h)
            if _polygon_hits_obstacle(poly, obs):
                raise ValueError(
                    f"obstacles[{i}] {obs.to_dict()} covers the start pose "
                    f"{[x, y, round(h, 6)]} (it overlaps the vehicle or implement)"
                )


def _polygon_hits_obstacle(poly: np.ndarray, obs: Obstacle) -> bool:
    import shapely

    shape = shapely.Polygon(poly)
    if obs.kind == "circle":
        assert obs.center is not None and obs.radius is not None
        return bool(shape.distance(shapely.Point(obs.center)) < obs.radius)
    return bool(shape.intersects(shapely.Polygon(obs.vertices)))


def load_scenario(path: str | Path, allow_outside_paths: bool | None = None) -> Scenario:
    """Read and validate a scenario file (``.yaml``, ``.yml`` or ``.json``); a ``track.csv`` it
    names must lie in its folder unless ``allow_outside_paths`` (None: the
    ``TRACTOR_GYM_ALLOW_OUTSIDE_PATHS`` environment variable)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"scenario file not found: {str(path)!r}")
    suffix = path.suffix.lower()
    if suffix not in (".json", ".yaml", ".yml"):
        raise ValueError(f"scenario file must end in .yaml, .yml or .json, got {str(path)!r}")
    text = read_bounded(path, "scenario file")  # size limit before reading
    where = repr(str(path))
    data = parse_json(text, where) if suffix == ".json" else parse_yaml(text, where)
    if not isinstance(data, Mapping):
        raise ValueError(f"{str(path)!r}: top level must be a mapping, got {type(data).__name__}")
    data = dict(data)
    data.setdefault("name", path.stem)
    return scenario_from_mapping(
        data, base_dir=path.parent, allow_outside_paths=allow_outside_paths
    )


def builtin_scenario_path(name: str) -> Path:
    """Path of a shipped scenario (``paper``, ``paper-platform``)."""
    from tractor_gym._resources import config_dir

    p = config_dir() / "scenarios" / f"{name}.yaml"
    if not p.is_file():
        valid = sorted(q.stem for q in (config_dir() / "scenarios").glob("*.yaml"))
        hint = did_you_mean(name, valid)
        raise ValueError(f"unknown scenario {name!r}{hint} (shipped: {valid})")
    return p
