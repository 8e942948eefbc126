"""Small helpers every floor may use (floor 0: imports nothing from tractor_gym).

One copy of each: the JSON-ready conversion, canonical JSON, atomic file writes, the git commit of
the checkout, the "did you mean" hint of error messages, and one row of a batched (Gymnasium
vector env) info dict. Angle wrapping lives in
:func:`tractor_gym.geometry.wrap_angle`.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import json
import math
import os
import subprocess
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "canonical_json",
    "did_you_mean",
    "file_sha256",
    "git_commit",
    "git_dirty",
    "info_row",
    "to_plain",
]


def to_plain(obj: Any, nonfinite: str = "keep", where: str = "value") -> Any:
    """A JSON-ready copy: mappings (and dataclass instances) to dicts with string keys, tuples and
    arrays to lists, numpy scalars to Python.

    Non-finite floats are kept (``nonfinite="keep"``), turned into ``None`` (``"none"``) or
    rejected with a ValueError naming ``where`` (``"raise"``); other objects are kept (``"keep"``),
    stringified (``"none"``) or rejected (``"raise"``).
    """
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v, nonfinite, where) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v, nonfinite, where) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist(), nonfinite, where)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isfinite(v) or nonfinite == "keep":
            return v
        if nonfinite == "none":
            return None
        raise ValueError(f"{where} holds a non-finite number: {obj!r}")
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_plain(dataclasses.asdict(obj), nonfinite, where)
    if obj is None or isinstance(obj, (str, int)) or nonfinite == "keep":
        return obj
    if nonfinite == "none":
        return str(obj)
    raise ValueError(
        f"{where} must be JSON-like (mappings, lists, numbers, strings), "
        f"got {type(obj).__name__}: {obj!r}"
    )


def file_sha256(path: str | Path, h: Any = None, chunk_bytes: int = 1 << 20) -> Any:
    """Feed the file at ``path`` to the hash ``h`` (default: a new sha256) in ``chunk_bytes``
    pieces: memory stays at one piece whatever the file's size. Returns ``h``."""
    import hashlib

    h = hashlib.sha256() if h is None else h
    with Path(path).open("rb") as fh:
        while piece := fh.read(chunk_bytes):
            h.update(piece)
    return h


def canonical_json(obj: Any, nonfinite: str = "none") -> str:
    """Sorted-key, compact JSON of :func:`to_plain` (``obj``): the input of every content hash."""
    return json.dumps(
        to_plain(obj, nonfinite=nonfinite),
        sort_keys=True,
        separators=(",", ":"),
        allow_nan=nonfinite == "keep",
    )


def _new_file_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file: 0o666 less the process umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: str | Path, data: bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never a part:
    a temporary file in the same directory, flushed (and fsync'ed), then ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _new_file_mode())  # mkstemp makes it 0600; a plain open() would not
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def atomic_write_text(path: str | Path, text: str, *, fsync: bool = True) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"), fsync=fsync)


def _git(*args: str, where: Path | None = None) -> str | None:
    """The stdout of ``git ARGS`` run in ``where`` (default: this package's folder), None when
    git cannot run there."""
    try:
        return subprocess.run(
            ["git", *args],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
            cwd=where if where is not None else Path(__file__).resolve().parent,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """``git rev-parse HEAD`` of the checkout holding this package, else ``"unknown"``."""
    return (_git("rev-parse", "HEAD") or "").strip() or "unknown"


def git_dirty(where: Path | None = None) -> bool | None:
    """Whether the checkout holding this package (or directory ``where``) has uncommitted changes
    (tracked files changed or untracked files git does not ignore), None when git cannot tell. :func:`git_commit` stays the
    bare 40-hex commit (parsed and shortened by its callers); provenance documents record this
    beside it, so a result computed on an uncommitted tree does not pass for that commit's."""
    out = _git("status", "--porcelain", where=where)
    return None if out is None else bool(out.strip())


def did_you_mean(value: Any, options: Iterable[Any], cutoff: float = 0.6) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``options`` to ``value``, else ``""``.

    The one hint format of every error message that rejects a name or key.
    """
    close = difflib.get_close_matches(str(value), [str(o) for o in options], n=1, cutoff=cutoff)
    return f"; did you mean {close[0]!r}?" if close else ""


def info_row(batch: Mapping[str, Any], k: int) -> dict[str, Any]:
    """Sub-env ``k``'s entries of a batched (Gymnasium vector) info dict: the keys whose ``_key``
    mask holds row ``k`` (nested mappings row by row), numpy scalars as Python numbers."""
    out: dict[str, Any] = {}
    for key, val in batch.items():
        if key.startswith("_"):
            continue
        mask = batch.get(f"_{key}")
        if mask is not None and not mask[k]:
            continue
        if isinstance(val, Mapping):
            out[key] = info_row(val, k)
        else:
            v = val[k]
            out[key] = v.item() if isinstance(v, np.generic) else v
    return out
