"""Numba's on-disk cache made aware of the files a cached function's compiled callees live in.

Floor 0 (below :mod:`tractor_gym.kernels` and :mod:`tractor_gym.step_kernel`): stdlib and numba
only. Numba's cache (``@njit(cache=True)``) keys a function's machine code on its *own* source
file's stamp only, yet that code inlines the compiled functions it calls from other files; after
such a file changes (an edit, a ``git checkout``) the caller's cache is stale and is loaded
anyway. :func:`register_dependencies` records, for a source file, the files its cached functions
call into; a cache locator put first in numba's list then wraps whichever locator numba would
have chosen (so ``NUMBA_CACHE_DIR``, the in-tree ``__pycache__`` and the user-wide fallbacks keep
working) and stamps the registered file's functions with its own stamp plus the content hash of
every dependency, so any change to one of them forces a recompile.

This relies on numba's private ``numba.core.caching`` API (numba is pinned in
``constraints.txt``); if that API is missing, or ``NUMBA_CACHE_LOCATOR_CLASSES`` replaces numba's
locator list (ours would never be asked), :func:`register_dependencies` warns once and returns
``False``, and the caller compiles without the cache (slow start, never stale).
"""

from __future__ import annotations

import functools
import hashlib
import os
import warnings
from typing import Any

__all__ = ["dependency_stamps", "register_dependencies", "registered_dependencies"]

# abspath of a dependent source file -> abspaths of the files its cached functions call into
_DEPENDENCIES: dict[str, tuple[str, ...]] = {}
_HOOK: list[type] = []  # the installed locator class, once
_WARNED: list[bool] = []


@functools.cache
def _file_hash(path: str, mtime_ns: int, size_bytes: int) -> str:
    """sha256 of a file's bytes; the stat fields key the memo so an edited file is re-hashed."""
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def dependency_stamps(py_file: str) -> tuple[tuple[str, str], ...]:
    """``(path, sha256)`` of each file registered for *py_file* (empty if none)."""
    out = []
    for dep in _DEPENDENCIES.get(os.path.abspath(py_file), ()):
        try:
            st = os.stat(dep)
            out.append((dep, _file_hash(dep, st.st_mtime_ns, st.st_size)))
        except OSError:  # removed since registering: a stamp no cache entry carries
            out.append((dep, "unreadable"))
    return tuple(out)


def registered_dependencies(py_file: str) -> tuple[str, ...]:
    """The absolute paths registered as *py_file*'s dependencies."""
    return _DEPENDENCIES.get(os.path.abspath(py_file), ())


def _warn_once(reason: str, stacklevel: int = 4) -> None:
    if not _WARNED:
        _WARNED.append(True)
        warnings.warn(
            f"tractor_gym.numba_cache: cannot hook numba's cache ({reason}); the fused step "
            "compiles without the on-disk cache (slow start, never stale)",
            RuntimeWarning,
            stacklevel=stacklevel,
        )


def _install() -> bool:
    """Put the dependency-aware locator first in numba's locator list; False if impossible."""
    if _HOOK:
        return True
    try:
        from numba import config
        from numba.core import caching  # numba's private cache machinery (pinned version)

        impl = caching.CacheImpl
        base = caching._CacheLocator
        classes = impl._locator_classes
        if not isinstance(classes, list):
            raise TypeError(f"CacheImpl._locator_classes is a {type(classes).__name__}")
        if getattr(config, "CACHE_LOCATOR_CLASSES", None):
            # numba then uses the user's locator list and never consults ours
            raise TypeError("NUMBA_CACHE_LOCATOR_CLASSES is set")
    except (ImportError, AttributeError, TypeError) as exc:
        _warn_once(str(exc))
        return False

    class DependencyAwareLocator(base):  # type: ignore[misc, valid-type]
        """Wraps numba's own locator; stamps a registered file with its dependencies too."""

        def __init__(self, inner: Any, py_file: str) -> None:
            self._inner = inner
            self._py_file = py_file

        def ensure_cache_path(self) -> None:
            self._inner.ensure_cache_path()

        def get_cache_path(self) -> str:
            return self._inner.get_cache_path()

        def get_source_stamp(self) -> tuple:
            return (self._inner.get_source_stamp(), *dependency_stamps(self._py_file))

        def get_disambiguator(self) -> str:
            return self._inner.get_disambiguator()

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if os.path.abspath(py_file) not in _DEPENDENCIES:
                return None  # numba's next locator handles it, unchanged
            for other in impl._locator_classes:
                if other is cls:
                    continue
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner, py_file)
            return None

    classes.insert(0, DependencyAwareLocator)
    _HOOK.append(DependencyAwareLocator)
    return True


def register_dependencies(py_file: str, *dependencies: str) -> bool:
    """Stamp *py_file*'s cached numba functions with *dependencies*' contents as well.

    Call it before the decorators of *py_file* run (numba picks the locator and reads the stamp
    at decoration time). Returns True when the hook is in place, so ``@njit(cache=<result>)``;
    False (after one warning) when numba's private API is missing or a dependency is not a
    regular file (a zip or frozen install: its contents cannot be hashed): compile uncached then.
    """
    if not _install():
        return False
    deps = tuple(os.path.abspath(d) for d in dependencies)
    for dep in deps:
        if not os.path.isfile(dep):
            _warn_once(f"the dependency {dep!r} is not a regular file", stacklevel=3)
            return False
    key = os.path.abspath(py_file)
    _DEPENDENCIES[key] = tuple(dict.fromkeys(_DEPENDENCIES.get(key, ()) + deps))
    return True
