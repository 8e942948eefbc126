"""A student that estimates a truth-fed teacher's privileged inputs from the actor's own history
(floor 6; issue 22 item 4, RMA-style teacher-student adaptation).

A ``ppo-truth`` teacher (``interface.truth``, ``truth_input: actor``) observes the normalised
true conditions in the last K columns of its observation. The student maps a window of the
*actor part* of the teacher's observations (everything but those K columns: what every agent
sees) to an estimate of those K features; the deployed agent
(:class:`baselines.agents.learned.StudentAgent`) is the teacher's actor fed the estimate, never
the truth.

- :class:`StudentWindow`: the last ``(window - 1) * stride + 1`` actor parts of each of N rows
  (a ring buffer; the episode's first row is repeated before it, as the interface's history does);
  :meth:`StudentWindow.features` gives ``window`` frames ``stride`` steps apart, newest first,
  flattened (N, window * D). The same code serves batched collection and one deployed episode.
- :class:`Student`: a tanh MLP (numpy forward pass: deployment needs no torch) with the input
  standardisation it was trained with.
- The safe format (no pickle, like :mod:`baselines.agents.sb3_io`): ``student.json`` (format
  tag, the truth names, window, stride, the layer sizes) and ``student.npz`` (the weights and
  the input mean / std), read within the input limits (:func:`tractor_gym.limits.read_json_file`,
  :func:`tractor_gym.limits.read_npz`; finite weights; ``window`` <= :data:`MAX_WINDOW`,
  ``stride`` <= :data:`MAX_STRIDE`, ``(window - 1) * stride`` <= :data:`MAX_SPAN_STEPS`).

Imports: ``numpy``, :mod:`baselines.agents.interface_spec` (the truth names, the estimator),
``tractor_gym``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents.interface_spec import TRUTH_FIELDS, Estimates
from tractor_gym.limits import LIMITS, LimitError, read_json_file, read_npz
from tractor_gym.utils import atomic_write_text, file_sha256

__all__ = [
    "MAX_SPAN_STEPS",
    "MAX_STRIDE",
    "MAX_WINDOW",
    "STUDENT_FORMAT",
    "STUDENT_JSON",
    "STUDENT_NPZ",
    "Student",
    "StudentWindow",
    "check_window",
    "is_student_dir",
    "load_student",
    "save_student",
    "student_fingerprint",
]

STUDENT_JSON = "student.json"
STUDENT_NPZ = "student.npz"
STUDENT_FORMAT = "tractor-gym-student"
STUDENT_FORMAT_VERSION = 1
#: bounds on a student's window (a file from anywhere must not allocate without limit)
MAX_WINDOW = 256  # frames
MAX_STRIDE = 1000  # steps between frames
MAX_SPAN_STEPS = 20_000  # (window - 1) * stride: the steps one window covers


def check_window(window: Any, stride: Any, where: str = "student") -> tuple[int, int]:
    """``(window, stride)`` as ints within :data:`MAX_WINDOW`, :data:`MAX_STRIDE` and
    :data:`MAX_SPAN_STEPS`; a ValueError naming the field and the value otherwise."""
    for key, v, cap in (("window", window, MAX_WINDOW), ("stride", stride, MAX_STRIDE)):
        if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= cap:
            raise ValueError(f"{where}: {key} must be an integer in [1, {cap}], got {v!r}")
    span = (window - 1) * stride
    if span > MAX_SPAN_STEPS:
        raise ValueError(
            f"{where}: (window - 1) * stride = {span} steps exceeds {MAX_SPAN_STEPS} "
            f"(window {window}, stride {stride})"
        )
    return int(window), int(stride)


class StudentWindow:
    """The last ``(window - 1) * stride + 1`` actor parts (D,) of N rows (float32)."""

    def __init__(self, n: int, dim: int, window: int, stride: int):
        self.window, self.stride = check_window(int(window), int(stride), "student window")
        self.dim = int(dim)
        self.length = (self.window - 1) * self.stride + 1
        self.buf = np.zeros((int(n), self.length, self.dim), np.float32)
        self.pos = 0  # the column of the newest row (the ring's head, shared by all rows)

    def reset_rows(self, rows: np.ndarray, first: np.ndarray) -> None:
        """Start the episodes of ``rows`` (bool (N,) or indices) at actor parts ``first``
        (len(rows), D): the whole window holds the first one."""
        self.buf[rows] = np.asarray(first, np.float32)[:, None, :]

    def push(self, parts: np.ndarray) -> None:
        """Append each row's newest actor part (N, D)."""
        self.pos = (self.pos + 1) % self.length
        self.buf[:, self.pos] = np.asarray(parts, np.float32)

    def features(self) -> np.ndarray:
        """(N, window * D): ``window`` frames ``stride`` steps apart, newest first."""
        idx = (self.pos - self.stride * np.arange(self.window)) % self.length
        return self.buf[:, idx].reshape(len(self.buf), -1)


@dataclass(frozen=True)
class Student:
    """A tanh MLP from the window's features (N, window * D) to the K truth features; each frame
    holds the ``columns`` (D,) of the actor part (``part_dim`` wide)."""

    names: tuple[str, ...]
    window: int
    stride: int
    part_dim: int
    columns: np.ndarray  # (C,) int: which actor-part columns a frame holds
    in_mean: np.ndarray
    in_std: np.ndarray
    weights: tuple[np.ndarray, ...]  # (in, out) per layer
    biases: tuple[np.ndarray, ...]
    #: each frame also holds the :class:`~baselines.agents.interface_spec.Estimates` features
    #: (course offset, identified dead time, lag, rate limit: from sensed data, like ``mpc``)
    estimates: bool = False

    @property
    def input_dim(self) -> int:
        """The window's per-frame width D (the columns, then the estimates' features)."""
        return len(self.columns) + (Estimates.N if self.estimates else 0)

    def frame(self, parts: np.ndarray, est: np.ndarray | None = None) -> np.ndarray:
        """The frames (N, D) of actor parts (N, part_dim) and (``estimates``) the estimates'
        features (N, Estimates.N)."""
        parts = np.asarray(parts, np.float32)
        if parts.shape[-1] != self.part_dim:
            raise ValueError(f"student: the actor part has {parts.shape[-1]} values, not {self.part_dim}")
        if not self.estimates:
            return parts[:, self.columns]
        if est is None:
            raise ValueError("student: this student's frames need the estimates' features")
        return np.concatenate([parts[:, self.columns], np.asarray(est, np.float32)], axis=1)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The estimated truth features (N, K) float32 of window features ``x`` (N, window*D)."""
        h = (np.asarray(x, np.float64) - self.in_mean) / self.in_std
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ w + b
            if i < last:
                h = np.tanh(h)
        return h.astype(np.float32)


def is_student_dir(path: str | Path) -> bool:
    """Whether ``path`` holds a student (``student.json``)."""
    return (Path(path) / STUDENT_JSON).is_file()


def save_student(path: str | Path, student: Student, source: dict[str, Any] | None = None) -> None:
    """Write ``student.json`` and ``student.npz`` into ``path`` (each atomically)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    arrays = {
        "in_mean": student.in_mean,
        "in_std": student.in_std,
        "columns": np.asarray(student.columns, np.int64),
    }
    for i, (w, b) in enumerate(zip(student.weights, student.biases)):
        arrays[f"w{i}"], arrays[f"b{i}"] = np.asarray(w), np.asarray(b)
    tmp = path / f".{STUDENT_NPZ}.tmp"
    with tmp.open("wb") as fh:
        np.savez(fh, **arrays)
    tmp.replace(path / STUDENT_NPZ)
    meta = {
        "format": STUDENT_FORMAT,
        "format_version": STUDENT_FORMAT_VERSION,
        "names": list(student.names),
        "window": student.window,
        "stride": student.stride,
        "layers": [int(w.shape[1]) for w in student.weights],
        "input_dim": student.input_dim,
        "part_dim": student.part_dim,
        "estimates": bool(student.estimates),
        "source": dict(source or {}),
    }
    atomic_write_text(path / STUDENT_JSON, json.dumps(meta, indent=1) + "\n")


def student_fingerprint(path: str | Path, h: Any) -> Any:
    """Feed the student's files (``student.json``, ``student.npz``) to the hash ``h`` in
    pieces, each refused past its input limit before it is read. Returns ``h``."""
    path = Path(path)
    for name, cap, limit in (
        (STUDENT_JSON, LIMITS.max_file_bytes, "max_file_bytes"),
        (STUDENT_NPZ, LIMITS.max_npz_bytes, "max_npz_bytes"),
    ):
        size = (path / name).stat().st_size
        if size > cap:
            raise LimitError(f"student {str(path)!r}: {name} has {size} bytes", limit)
        file_sha256(path / name, h)  # the bytes alone: the same digest as the earlier whole-file reads
    return h


def _array(arrays: dict[str, np.ndarray], key: str, shape: tuple[int, ...], where: str) -> np.ndarray:
    """``arrays[key]`` as float64 of ``shape``, finite; a ValueError naming the array."""
    a = arrays.get(key)
    if a is None or a.shape != shape or a.dtype.kind not in "fiu":
        got = "missing" if a is None else f"{a.dtype} {a.shape}"
        raise ValueError(f"{where}: {key} must be a float array of shape {shape}, got {got}")
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{where}: {key} holds non-finite values")
    return a


def _int(meta: dict[str, Any], key: str, where: str) -> int:
    v = meta.get(key)
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise ValueError(f"{where}: {key} must be an integer >= 1, got {v!r}")
    return v


def load_student(path: str | Path) -> Student:
    """Read a student saved by :func:`save_student` (no pickle); a ValueError naming the file
    and the field for anything that does not fit."""
    path = Path(path)
    where = str(path / STUDENT_JSON)
    try:
        meta = read_json_file(path / STUDENT_JSON, "student file", mapping=True)
    except OSError as exc:
        raise ValueError(f"{where}: not readable ({exc})") from None
    if meta.get("format") != STUDENT_FORMAT:
        raise ValueError(f"{where}: format must be {STUDENT_FORMAT!r}")
    if meta.get("format_version") != STUDENT_FORMAT_VERSION:
        raise ValueError(f"{where}: format_version {meta.get('format_version')!r} is not supported")
    names = meta.get("names")
    if not isinstance(names, list) or not names or any(n not in TRUTH_FIELDS for n in names):
        raise ValueError(f"{where}: names must be a list of {TRUTH_FIELDS}, got {names!r}")
    window, stride = check_window(meta.get("window"), meta.get("stride"), where)
    layers = meta.get("layers")
    if not isinstance(layers, list) or not layers:
        raise ValueError(f"{where}: layers must be a non-empty list, got {layers!r}")
    arrays = read_npz(path / STUDENT_NPZ, "student")
    part_dim, d_frame = _int(meta, "part_dim", where), _int(meta, "input_dim", where)
    est = meta.get("estimates", False)
    if not isinstance(est, bool):
        raise ValueError(f"{where}: estimates must be true or false, got {est!r}")
    n_cols = d_frame - (Estimates.N if est else 0)
    cols = arrays.get("columns")
    if (
        cols is None or cols.shape != (n_cols,) or cols.dtype.kind not in "iu"
        or cols.min() < 0 or cols.max() >= part_dim
    ):
        raise ValueError(f"{path / STUDENT_NPZ}: columns must be {n_cols} indices in [0, {part_dim})")
    n_in = d_in = d_frame * window
    npz = str(path / STUDENT_NPZ)
    ws, bs = [], []
    for i, width in enumerate(layers):
        if not isinstance(width, int) or isinstance(width, bool) or width < 1:
            raise ValueError(f"{where}: layers[{i}] must be an integer >= 1, got {width!r}")
        ws.append(_array(arrays, f"w{i}", (d_in, width), f"{npz} (layer {i})"))
        bs.append(_array(arrays, f"b{i}", (width,), f"{npz} (layer {i})"))
        d_in = width
    if layers[-1] != len(names):
        raise ValueError(f"{where}: the last layer has {layers[-1]} outputs for {len(names)} names")
    mean = _array(arrays, "in_mean", (n_in,), npz)
    std = _array(arrays, "in_std", (n_in,), npz)
    if not np.all(std > 0):
        raise ValueError(f"{npz}: in_std must be > 0")
    return Student(
        tuple(names), window, stride, part_dim, cols.astype(np.int64), mean, std,
        tuple(ws), tuple(bs), est,
    )

