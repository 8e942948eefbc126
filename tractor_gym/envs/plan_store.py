"""On-disk store of verified plans of generated scenarios (floor 4), so that a reset of a
scenario planned before (by this process or any other) does no planning.

Layout: ``<root>/<namespace>/<split>/<index>.plan``, one file per scenario. The namespace is a
hash of everything a plan depends on: :data:`PLAN_FORMAT` (this file's record layout), the env
revision (``ENV_REVISION``, given by the env: a planner change that alters results bumps it),
the generator version and, for a bounded split, its content hash
(:func:`tractor_gym.generator.split_hash`), the vehicle spec and the planner config. Every record
also holds the sha256 of its scenario's canonical JSON, checked against the scenario the
generator gives on load: a record that does not match (or does not load) is never used, it is
planned again and overwritten. Writes are atomic (temporary file + ``os.replace``), so
concurrent workers filling the same store see whole files; two writers of one scenario write
the same plan. The store changes no episode: a record holds the attempt the planner used and
the strata of the infeasible draws before it (replayed into ``redraw_stats``).

Records are pickles read by an unpickler with an exact allowlist (:data:`RECORD_GLOBALS`): numpy
arrays, dtypes and scalars through numpy's own pickle helpers, and the few plan dataclasses a
record holds; anything else (``numpy.memmap``, which opens files, any other class or function)
is refused and the scenario planned again. The allowed classes are rebuilt from their fields
(no constructor runs), but a record is still trusted data: a forged one can hold a wrong plan
whose scenario hash matches, so use stores you (or your cluster) wrote.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_gym import generator
from tractor_gym.utils import atomic_write_bytes, canonical_json

__all__ = [
    "PLAN_FORMAT", "PLAN_STORE_ENV", "RECORD_GLOBALS", "PlanRecord", "PlanStore", "loads_record",
    "make_plan_store", "scenario_sha",
]

#: version of the record layout; a change invalidates every stored plan
PLAN_FORMAT = 2  # 2: Plan / Detour / PlannerConfig pickled from tractor_gym.planning.plan
#: environment variable naming the default store directory (``plan_store=None``)
PLAN_STORE_ENV = "TRACTOR_GYM_PLAN_STORE"
_MAX_RECORD_BYTES = 64 * 2**20  # a record larger than this is not read (a plan is ~0.1-1 MB)
#: every (module, name) a record's pickle may reference, found by pickling real records (of all
#: three splits) and listing the globals they load; numpy 1.x spells ``numpy._core`` as
#: ``numpy.core``, and arrays pickled below protocol 5 use ``ndarray`` + ``_reconstruct``
RECORD_GLOBALS = frozenset(
    [("numpy", "ndarray"), ("numpy", "dtype")]
    + [(f"numpy.{core}.multiarray", name) for core in ("_core", "core")
       for name in ("_reconstruct", "scalar")]
    + [(f"numpy.{core}.numeric", "_frombuffer") for core in ("_core", "core")]
    + [
        ("tractor_gym.envs.plan_store", "PlanRecord"),
        ("tractor_gym.geometry", "ReferencePath"),
        ("tractor_gym.planning.ofc", "OFC"),
        ("tractor_gym.planning.plan", "Detour"),
        ("tractor_gym.planning.plan", "Plan"),
        ("tractor_gym.planning.plan", "PlannerConfig"),
        ("tractor_gym.planning.tangent", "InitialPath"),
        ("tractor_gym.planning.tangent", "Segment"),
    ]
)


def make_plan_store(spec: str | Path | bool | None, env_revision: int) -> PlanStore | None:
    """The store of an env's ``plan_store`` argument: a directory; None: the directory in
    ``$TRACTOR_GYM_PLAN_STORE`` if set, else no store; False: no store."""
    if spec is None:
        spec = os.environ.get(PLAN_STORE_ENV) or None
    if spec is None or spec is False:
        return None
    if spec is True or not isinstance(spec, (str, Path)) or not str(spec).strip():
        raise ValueError(f"plan_store must be a directory path, None or False, got {spec!r}")
    return PlanStore(spec, env_revision)


def scenario_sha(scenario: Any) -> str:
    """sha256 of a scenario's canonical JSON (what a record is checked against)."""
    return hashlib.sha256(canonical_json(scenario.to_dict()).encode()).hexdigest()


@dataclass(frozen=True)
class PlanRecord:
    """A stored plan: the attempt it is for, the strata of the infeasible attempts before it,
    the scenario's sha256 and the planner's result."""

    split: str
    index: int
    attempt: int
    redraws: tuple[str, ...]
    scenario_sha: str
    plan: Any


class _SafeUnpickler(pickle.Unpickler):
    """Loads only the globals of :data:`RECORD_GLOBALS`, nothing else."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in RECORD_GLOBALS:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(
            f"plan store: refusing to load {module}.{name} (not one of the numpy helpers or "
            "plan classes a record holds)"
        )


def loads_record(data: bytes) -> Any:
    """Unpickle a record's bytes with the allowlist of :data:`RECORD_GLOBALS`; a pickle that
    references anything else raises ``pickle.UnpicklingError`` naming it (before it is built)."""
    return _SafeUnpickler(io.BytesIO(data)).load()


class PlanStore:
    """Plans of generated scenarios under ``root`` (see the module docstring).

    ``env_revision`` is the env's result revision (part of every namespace). ``load`` returns a
    :class:`PlanRecord` or None (absent, stale, unreadable) and writes nothing; ``save`` writes one
    atomically, and a failed write only warns (:attr:`write_error`).
    Picklable (as its root and revision).
    """

    def __init__(self, root: str | Path, env_revision: int) -> None:
        if not isinstance(root, (str, Path)) or not str(root):
            raise ValueError(f"plan_store must be a directory path, got {root!r}")
        self.root = Path(root).expanduser()
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"plan_store: {str(self.root)!r} is not a directory")
        self.env_revision = int(env_revision)
        self._namespaces: dict[tuple[str, str, str], tuple[Path, dict[str, Any]]] = {}
        #: the first failed write (None if none): later saves are skipped, plans still read
        self.write_error: OSError | None = None
        self.hits = 0
        self.misses = 0

    def __getstate__(self) -> dict[str, Any]:
        return {"root": self.root, "env_revision": self.env_revision}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["root"], state["env_revision"])

    def __repr__(self) -> str:
        return f"PlanStore({str(self.root)!r}, env_revision={self.env_revision})"

    # ------------------------------------------------------------------------------ layout
    def namespace(self, split: str, vspec: str | Mapping, planner_key: str) -> Path:
        """The folder of ``split``'s plans for vehicle ``vspec`` and planner ``planner_key``
        (:meth:`save` writes a ``namespace.json`` there that says what it is; reading writes
        nothing, so a read-only store can be read)."""
        return self._namespace(split, vspec, planner_key)[0]

    def _namespace(
        self, split: str, vspec: str | Mapping, planner_key: str
    ) -> tuple[Path, dict[str, Any]]:
        vkey = canonical_json(vspec)
        key = (split, vkey, planner_key)
        hit = self._namespaces.get(key)
        if hit is not None:
            return hit
        base = vspec if isinstance(vspec, str) else str(vspec.get("base", "df2204"))
        content = (
            "unbounded" if generator.split_size(split) is None
            else generator.split_hash(split, base)
        )
        meta = {
            "plan_format": PLAN_FORMAT,
            "env_revision": self.env_revision,
            "generator_version": generator.GENERATOR_VERSION,
            "split": split,
            "split_content": content,
            "vehicle": vkey,
            "planner": planner_key,
        }
        digest = hashlib.sha256(canonical_json(meta).encode()).hexdigest()[:24]
        folder = self.root / f"f{PLAN_FORMAT}-r{self.env_revision}-{digest}"
        self._namespaces[key] = (folder, meta)
        return folder, meta

    def path(self, split: str, index: int, vspec: str | Mapping, planner_key: str) -> Path:
        return self.namespace(split, vspec, planner_key) / split / f"{int(index)}.plan"

    # ------------------------------------------------------------------------------ records
    def load(
        self, split: str, index: int, vspec: str | Mapping, planner_key: str
    ) -> PlanRecord | None:
        """The stored record of ``split/index`` (None if absent or unreadable). The caller
        checks ``scenario_sha`` against the scenario of ``attempt``."""
        path = self.path(split, index, vspec, planner_key)
        try:
            with open(path, "rb") as fh:
                data = fh.read(_MAX_RECORD_BYTES + 1)
        except OSError:
            self.misses += 1
            return None
        rec = None
        if len(data) <= _MAX_RECORD_BYTES:
            try:
                rec = loads_record(data)
            except pickle.UnpicklingError as exc:  # refused (or broken): planned again
                if "refusing to load" in str(exc):
                    warnings.warn(f"{exc} in {path}; planning it again", stacklevel=2)
            except Exception:  # truncated or foreign: planned again, overwritten
                rec = None
        ok = (
            isinstance(rec, PlanRecord) and rec.split == split and rec.index == int(index)
            and getattr(rec.plan, "status", None) == "ok"
        )
        if ok:
            self.hits += 1
            return rec
        self.misses += 1
        return None

    def save(self, record: PlanRecord, vspec: str | Mapping, planner_key: str) -> Path | None:
        """Write ``record`` atomically (a concurrent reader sees the old file or this one), and
        the namespace's ``namespace.json`` if it has none. The store is a cache: a write that
        fails (read-only, permission denied, disk full) warns once, is kept in
        :attr:`write_error`, and this store writes nothing more (None); planning goes on as
        without a store."""
        if self.write_error is not None:
            return None
        folder, meta = self._namespace(record.split, vspec, planner_key)
        path = folder / record.split / f"{int(record.index)}.plan"
        data = pickle.dumps(record, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            info = folder / "namespace.json"
            if not info.exists():
                text = json.dumps(meta, indent=1) + "\n"
                atomic_write_bytes(info, text.encode(), fsync=False)
            return atomic_write_bytes(path, data, fsync=False)
        except OSError as exc:
            self.write_error = exc
            warnings.warn(
                f"plan store {str(self.root)!r}: cannot write ({exc}); plans are no longer "
                "stored by this process (episodes are unchanged)",
                stacklevel=2,
            )
            return None

    def count(self, split: str, vspec: str | Mapping, planner_key: str) -> int:
        """Number of stored records of ``split`` in this namespace."""
        folder = self.namespace(split, vspec, planner_key) / split
        try:
            return sum(1 for e in os.scandir(folder) if e.name.endswith(".plan"))
        except OSError:
            return 0
