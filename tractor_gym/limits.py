"""Documented input limits and bounded parsing of scenario files (floor 0).

A scenario file is data from anywhere: a few kilobytes must not cost minutes. Every limit below
is checked before the work it bounds (the file size before the file is read, nesting before it
is parsed, counts before elements are validated), and every error names the limit
(``limits.<name> = <value>``) so a user knows what to change. The limits sit far above anything
a field-work scenario needs (the generated splits use <= 3 obstacles, <= 9 vertices and <= 120 m
tracks); they are documented with their reasons in ``docs/scenarios.md``.

YAML is read with PyYAML's safe loader (libyaml when present; YAML 1.2 floats, so ``1e9`` is a
number, not text) that additionally rejects
aliases (``*name``: the "billion laughs" expansion bomb needs them and scenario files never do)
and duplicate keys (PyYAML would silently keep the last). JSON rejects duplicate keys too.

The same readers bound every other file the project reads from a directory it was handed (a
model directory's ``config.yaml``/``env_config.yaml``/``agent.json``, a run's ``run.json``):
:func:`read_yaml_file` and :func:`read_json_file`. :func:`read_npz` reads a ``.npz`` archive
within ``max_npz_bytes`` on disk and ``max_npz_uncompressed_bytes`` in memory, checking every
member's ``.npy`` header (shape, dtype) against the caps *before* allocating its array.
Errors quote file content only through :func:`excerpt` (a short, printable repr).
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

__all__ = [
    "LIMITS",
    "LimitError",
    "Limits",
    "check_tree",
    "excerpt",
    "parse_json",
    "parse_yaml",
    "read_bounded",
    "read_json_file",
    "read_npz",
    "read_yaml_file",
]


@dataclass(frozen=True)
class Limits:
    """Upper bounds on scenario input (SI units). See ``docs/scenarios.md#limits``."""

    max_file_bytes: int = 1_048_576  # scenario file or mission CSV (1 MiB)
    max_nesting_depth: int = 32  # nested lists/mappings in a file or mapping
    max_nodes: int = 200_000  # values (numbers, strings, lists, mappings) in a whole scenario
    max_metadata_nodes: int = 10_000  # values under ``metadata``
    max_metadata_bytes: int = 65_536  # characters of strings (keys and values) under ``metadata``
    max_obstacles: int = 100
    max_polygon_vertices: int = 64  # per obstacle polygon
    max_total_polygon_vertices: int = 2_000  # over all obstacle polygons
    max_boundary_vertices: int = 256
    max_track_points: int = 20_000  # track.points or mission CSV rows
    max_track_length_m: float = 5_000.0
    max_abs_coordinate_m: float = 1e10  # any x or y in the file
    max_extent_m: float = 20_000.0  # every point within this distance of the track start
    max_npz_bytes: int = 268_435_456  # a .npz file on disk (256 MiB; shipped policies ~100 kB)
    max_npz_uncompressed_bytes: int = 268_435_456  # all arrays of one .npz in memory (256 MiB)
    max_npz_arrays: int = 4_096  # members of one .npz
    max_excerpt_chars: int = 40  # file content quoted in an error message

    def describe(self, name: str) -> str:
        return f"limits.{name} = {getattr(self, name)}"


def excerpt(text: Any, limits: Limits | None = None) -> str:
    """A short printable quote of file content for an error message: at most
    ``max_excerpt_chars`` characters, non-printable ones escaped (``repr``), "..." when cut."""
    n = (limits or LIMITS).max_excerpt_chars
    s = text if isinstance(text, str) else str(text)
    cut = len(s) > n
    return repr(s[:n]) + ("..." if cut else "")


LIMITS = Limits()
_NAMES = {f.name for f in fields(Limits)}


class LimitError(ValueError):
    """Input exceeds a documented limit (a ValueError naming the limit)."""

    def __init__(self, what: str, limit: str, limits: Limits = LIMITS) -> None:
        assert limit in _NAMES, limit
        self.limit = limit
        super().__init__(f"{what} exceeds {limits.describe(limit)} (see docs/scenarios.md#limits)")


# ------------------------------------------------------------------------------------ nesting
_JSON_SKIP = re.compile(r'"(?:[^"\\]|\\.)*"')
_YAML_SKIP = re.compile(r'"(?:[^"\\]|\\.)*"|\'(?:[^\']|\'\')*\'|(?:^|(?<=\s))#[^\n]*', re.M)
_OPEN = np.zeros(256, dtype=np.int32)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1


def _bracket_depth(text: str, yaml: bool) -> int:
    """Deepest ``[``/``{`` nesting outside quoted strings (and YAML comments), vectorised."""
    stripped = (_YAML_SKIP if yaml else _JSON_SKIP).sub("", text)
    codes = np.frombuffer(stripped.encode("utf-8", "replace"), dtype=np.uint8)
    if codes.size == 0:
        return 0
    return int(np.cumsum(_OPEN[codes]).max(initial=0))


def _check_text(text: str, where: str, yaml: bool, limits: Limits) -> None:
    depth = _bracket_depth(text, yaml)
    if depth > limits.max_nesting_depth:
        raise LimitError(f"{where}: nesting depth {depth}", "max_nesting_depth", limits)


def check_tree(
    obj: Any,
    where: str,
    *,
    max_depth: int,
    max_nodes: int,
    max_str_chars: int | None = None,
    limits: Limits = LIMITS,
    depth_limit: str = "max_nesting_depth",
    nodes_limit: str = "max_nodes",
    chars_limit: str = "max_metadata_bytes",
) -> int:
    """Walk ``obj`` (mappings and lists) without recursion and stop at the first limit exceeded:
    depth, node count (shared references count every time they are met, so an expansion bomb
    stops after ``max_nodes`` steps) and, optionally, the characters of all strings. Returns the
    node count."""
    if max_nodes < 1:
        raise LimitError(f"{where}: more than {max_nodes} values", nodes_limit, limits)
    stack: list[tuple[Any, int]] = [(obj, 1)]
    nodes = 1
    chars = len(obj) if isinstance(obj, str) else 0
    while stack:
        node, depth = stack.pop()
        if type(node) is dict or (type(node) not in (list, tuple) and isinstance(node, Mapping)):
            values: Any = node.values()
            if max_str_chars is not None:
                chars += sum(len(k) for k in node if isinstance(k, str))
        elif isinstance(node, (list, tuple)):
            values = node
        else:
            continue
        if depth > max_depth:
            raise LimitError(f"{where}: nesting depth > {max_depth}", depth_limit, limits)
        nodes += len(values)
        if nodes > max_nodes:
            raise LimitError(f"{where}: more than {max_nodes} values", nodes_limit, limits)
        for v in values:
            t = type(v)
            if t is dict or t is list or t is tuple:
                stack.append((v, depth + 1))
            elif t is str or isinstance(v, str):
                chars += len(v)
            elif isinstance(v, (Mapping, list, tuple)):
                stack.append((v, depth + 1))
        if max_str_chars is not None and chars > max_str_chars:
            raise LimitError(f"{where}: {chars}+ characters of text", chars_limit, limits)
    return nodes


# ------------------------------------------------------------------------------------ parsers
@functools.cache
def _yaml_loader():
    import yaml

    base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

    class BoundedLoader(base):  # type: ignore[misc, valid-type]
        """Safe loader without aliases and without duplicate keys."""

        def construct_object(self, node, deep=False):
            if node in self.constructed_objects or node in self.recursive_objects:
                mark = node.start_mark
                raise ValueError(
                    f"YAML alias (*name) of the anchor (&name) at line {mark.line + 1}: "
                    "aliases are not allowed in scenario files (they can expand a small file "
                    "into a huge document)"
                )
            return super().construct_object(node, deep)

        def construct_mapping(self, node, deep=False):
            if isinstance(node, yaml.MappingNode):
                seen: dict[tuple[str, str], int] = {}
                for key_node, _value in node.value:
                    if isinstance(key_node, yaml.ScalarNode):
                        key = (key_node.tag, key_node.value)
                        line = key_node.start_mark.line + 1
                        if key in seen:
                            raise ValueError(
                                f"duplicate key {key_node.value!r} at line {line} (first at "
                                f"line {seen[key]}): each key may appear once"
                            )
                        seen[key] = line
            return super().construct_mapping(node, deep)

    # YAML 1.2 floats: PyYAML (YAML 1.1) reads 1e9 or 1E-3 as strings
    BoundedLoader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(
            r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
            |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
            |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
            |[-+]?\.(?:inf|Inf|INF)
            |\.(?:nan|NaN|NAN))$""",
            re.X,
        ),
        list("-+0123456789."),
    )
    return BoundedLoader


def parse_yaml(text: str, where: str, limits: Limits = LIMITS) -> Any:
    """Parse YAML text within the limits (size, nesting; no aliases, no duplicate keys)."""
    import yaml

    _check_size(text, where, limits)
    _check_text(text, where, True, limits)
    loader = _yaml_loader()(text)
    try:
        data = loader.get_single_data()
    except RecursionError:
        raise LimitError(f"{where}: nesting", "max_nesting_depth", limits) from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{where}: cannot parse YAML: {_yaml_problem(exc)}") from None
    finally:
        loader.dispose()
    check_tree(
        data, where, max_depth=limits.max_nesting_depth, max_nodes=limits.max_nodes, limits=limits
    )
    return data


def _yaml_problem(exc: Any) -> str:
    """What went wrong and where (line, column), without PyYAML's snippet of the file's text."""
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None)
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    if problem is None:
        return type(exc).__name__
    text = str(problem)
    if mark is not None:
        text += f" (line {mark.line + 1}, column {mark.column + 1})"
    return excerpt(text, Limits(max_excerpt_chars=120))[1:-1] if len(text) > 120 else text


def _no_duplicates(where: str):
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in pairs:
            if k in out:
                raise ValueError(f"{where}: duplicate key {k!r}: each key may appear once")
            out[k] = v
        return out

    return hook


def parse_json(text: str, where: str, limits: Limits = LIMITS) -> Any:
    """Parse JSON text within the limits (size, nesting; no duplicate keys)."""
    _check_size(text, where, limits)
    _check_text(text, where, False, limits)
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates(where))
    except RecursionError:
        raise LimitError(f"{where}: nesting", "max_nesting_depth", limits) from None
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{where}: cannot parse JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from None
    check_tree(
        data, where, max_depth=limits.max_nesting_depth, max_nodes=limits.max_nodes, limits=limits
    )
    return data


def _check_size(text: str, where: str, limits: Limits) -> None:
    if len(text) > limits.max_file_bytes:
        raise LimitError(f"{where}: {len(text)} characters", "max_file_bytes", limits)


def _regular(p: Any, where: str) -> int:
    """The size of ``p`` when it is a regular file (a FIFO or a device would block or never end:
    refused before it is opened)."""
    import stat

    try:
        st = p.stat()
    except FileNotFoundError:
        raise ValueError(f"{where}: file not found: {str(p)!r}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{where} {str(p)!r}: not a regular file")
    return int(st.st_size)


def read_bounded(
    path: Any, where: str, limits: Limits = LIMITS, max_bytes: int | None = None
) -> str:
    """Read a UTF-8 text file (a leading byte-order mark is dropped), refusing files larger
    than ``max_file_bytes`` (or ``max_bytes``) before reading them, and anything but a regular
    file."""
    from pathlib import Path

    p = Path(path)
    cap = limits.max_file_bytes if max_bytes is None else int(max_bytes)
    size = _regular(p, where)
    if size > cap:
        raise LimitError(f"{where} {str(p)!r}: {size} bytes", "max_file_bytes", limits)
    with p.open("rb") as fh:
        raw = fh.read(cap + 1)  # the file may grow between stat and read (or be in /proc)
    if len(raw) > cap:
        raise LimitError(f"{where} {str(p)!r}: more bytes", "max_file_bytes", limits)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{where} {str(p)!r}: not UTF-8 text (byte {exc.start}: {exc.reason})"
        ) from None


def _as_mapping(data: Any, where: str, path: Any, mapping: bool) -> Any:
    if mapping:
        if data is None:
            return {}
        if not isinstance(data, Mapping):
            raise ValueError(
                f"{where} {str(path)!r}: the top level must be a mapping, got "
                f"{type(data).__name__}"
            )
    return data


def read_yaml_file(path: Any, where: str, limits: Limits = LIMITS, mapping: bool = False) -> Any:
    """A YAML file read and parsed within the limits (:func:`read_bounded`, :func:`parse_yaml`:
    safe tags only, no aliases, no duplicate keys, bounded nesting and values). An empty file
    is None (``{}`` with ``mapping``, which also requires a mapping at the top)."""
    text = read_bounded(path, where, limits)
    return _as_mapping(parse_yaml(text, f"{where} {str(path)!r}", limits), where, path, mapping)


def read_json_file(path: Any, where: str, limits: Limits = LIMITS, mapping: bool = False) -> Any:
    """A JSON file read and parsed within the limits (:func:`read_bounded`, :func:`parse_json`);
    ``mapping``: the top level must be a mapping."""
    text = read_bounded(path, where, limits)
    return _as_mapping(parse_json(text, f"{where} {str(path)!r}", limits), where, path, mapping)


def read_npz(path: Any, where: str, limits: Limits = LIMITS) -> dict[str, np.ndarray]:
    """The arrays of a ``.npz`` archive, never pickles, within the limits: the file's size
    (``max_npz_bytes``) before it is opened, the member count (``max_npz_arrays``), and each
    member's ``.npy`` header (a numeric or bool dtype, a shape whose bytes fit what is left of
    ``max_npz_uncompressed_bytes`` and agree with the member's size in the archive) before
    its array is allocated. Members are read through zipfile, which stops at the declared
    size, so a member cannot inflate past its header."""
    import zipfile
    from pathlib import Path

    p = Path(path)
    size = _regular(p, where)
    if size > limits.max_npz_bytes:
        raise LimitError(f"{where} {str(p)!r}: {size} bytes", "max_npz_bytes", limits)
    fmt = np.lib.format
    out: dict[str, np.ndarray] = {}
    left = limits.max_npz_uncompressed_bytes
    try:
        zf = zipfile.ZipFile(p)
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{where} {str(p)!r}: not a .npz archive ({exc})") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > limits.max_npz_arrays:
            raise LimitError(f"{where} {str(p)!r}: {len(infos)} arrays", "max_npz_arrays", limits)
        for info in infos:
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            label = f"{where} {str(p)!r} array {excerpt(name)}"
            if info.file_size > left:
                raise LimitError(
                    f"{label}: {info.file_size} bytes uncompressed",
                    "max_npz_uncompressed_bytes",
                    limits,
                )
            try:
                with zf.open(info) as fh:
                    version = fmt.read_magic(fh)
                    if version == (1, 0):
                        shape, fortran, dtype = fmt.read_array_header_1_0(fh)
                    elif version in ((2, 0), (3, 0)):
                        shape, fortran, dtype = fmt.read_array_header_2_0(fh)
                    else:
                        raise ValueError(f"npy format version {version}")
                    if dtype.hasobject or dtype.kind not in "biufc":
                        raise ValueError(f"dtype {dtype} is not numeric")
                    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
                    header = fh.tell()
                    if nbytes > left:
                        raise LimitError(
                            f"{label}: shape {shape} ({nbytes} bytes)",
                            "max_npz_uncompressed_bytes",
                            limits,
                        )
                    if header + nbytes != info.file_size:
                        raise ValueError(
                            f"header shape {shape} ({nbytes} bytes) does not match the "
                            f"member's {info.file_size - header} bytes"
                        )
                    data = bytearray(nbytes)  # within the caps: allocated once, filled
                    view, got = memoryview(data), 0
                    while got < nbytes:  # in 1 MiB pieces: no second copy of the array
                        piece = fh.read(min(1 << 20, nbytes - got))
                        if not piece:
                            break
                        view[got : got + len(piece)] = piece
                        got += len(piece)
                    if got != nbytes or fh.read(1):
                        raise ValueError(f"{got} bytes of data, header says {nbytes}")
            except LimitError:
                raise
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, RuntimeError) as exc:
                raise ValueError(f"{label}: not a valid .npy member: {exc}") from None
            arr = np.frombuffer(data, dtype=dtype)  # a writable view of the buffer, no copy
            out[name] = arr.reshape(shape, order="F" if fortran else "C")
            left -= nbytes
    return out
