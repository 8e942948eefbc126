"""tractor_gym.numba_cache: a cached numba function recompiles when a file it calls into changes."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from tractor_gym import kernels, numba_cache, step_kernel

_A = """
from numba import njit

@njit
def f():
    return {value}
"""

_B = """
from numba import njit

import a
from tractor_gym import numba_cache

_CACHED = {register}

@njit(cache=_CACHED)
def g():
    return a.f()
"""

_RUN = "import b; print(b.g()); print(sum(b.g.stats.cache_hits.values()))"


def _run(tmp: Path) -> tuple[int, int]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "cache"))
    env["PYTHONPATH"] = os.pathsep.join([str(tmp), env.get("PYTHONPATH", "")])
    out = subprocess.run(
        [sys.executable, "-c", _RUN], cwd=tmp, env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    return int(out[0]), int(out[1])


def _first_line(code: str, **env: str) -> str:
    """The first line a Python snippet prints in a fresh interpreter (with ``env`` set)."""
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        env=dict(os.environ, **env),
    ).stdout.split("\n")[0]


def _edit_a(tmp: Path, value: str) -> None:
    path = tmp / "a.py"
    before = path.stat()
    path.write_text(textwrap.dedent(_A.format(value=value)))
    # a different size and a later mtime, as an edit or a checkout gives
    os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns + 2_000_000_000))


def _scenario(tmp: Path, register: str) -> list[tuple[int, int]]:
    (tmp / "a.py").write_text(textwrap.dedent(_A.format(value="1")))
    (tmp / "b.py").write_text(textwrap.dedent(_B.format(register=register)))
    first = _run(tmp)
    second = _run(tmp)
    _edit_a(tmp, "20002")
    third = _run(tmp)
    return [first, second, third]


def test_registered_caller_recompiles_after_its_callee_file_changes(tmp_path: Path) -> None:
    runs = _scenario(tmp_path, 'numba_cache.register_dependencies(__file__, a.__file__)')
    assert [v for v, _ in runs] == [1, 1, 20002]
    assert runs[1][1] >= 1  # the unchanged second run did load b.g from the cache
    assert runs[2][1] == 0  # after a.py changed, b.g was compiled afresh, not loaded


def test_unregistered_caller_goes_stale(tmp_path: Path) -> None:
    # numba's own behaviour, which the hook exists for: the stale machine code is loaded
    runs = _scenario(tmp_path, "True")
    assert [v for v, _ in runs] == [1, 1, 1]


def test_step_kernel_is_stamped_with_kernels_py() -> None:
    deps = numba_cache.registered_dependencies(step_kernel.__file__)
    assert deps == (os.path.abspath(kernels.__file__),)
    stamp = step_kernel.env_step._cache._impl.locator.get_source_stamp()
    assert stamp[1:] == numba_cache.dependency_stamps(step_kernel.__file__)
    assert stamp[1][0] == os.path.abspath(kernels.__file__)
    # the batched env's loop and its typed-list helpers carry the same stamp
    for fn in (step_kernel.batch_step, step_kernel.list_filled, step_kernel.list_set):
        assert fn._cache._impl.locator.get_source_stamp() == stamp, fn.__name__


def test_missing_numba_api_falls_back_to_uncached_with_one_warning() -> None:
    code = (
        "import warnings\n"
        "from numba.core import caching\n"
        "del caching._CacheLocator\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    from tractor_gym import numba_cache\n"
        "    r = [numba_cache.register_dependencies('x.py', 'y.py') for _ in range(2)]\n"
        "print(r, len(w), 'cannot hook' in str(w[0].message))\n"
    )
    out = _first_line(code)
    assert out == "[False, False] 1 True"


def test_a_user_locator_list_falls_back_to_uncached() -> None:
    code = (
        "import warnings\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    from tractor_gym import numba_cache\n"
        "    r = numba_cache.register_dependencies('x.py', 'y.py')\n"
        "print(r, len(w), 'NUMBA_CACHE_LOCATOR_CLASSES' in str(w[0].message))\n"
    )
    out = _first_line(code, NUMBA_CACHE_LOCATOR_CLASSES="InTreeCacheLocator")
    assert out == "False 1 True"


def test_a_dependency_that_is_not_a_file_falls_back_to_uncached(tmp_path: Path) -> None:
    """A zip or frozen install: the dependency cannot be hashed, so no cache (and no crash)."""
    code = (
        "import warnings\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    from tractor_gym import numba_cache\n"
        f"    r = numba_cache.register_dependencies({str(tmp_path / 'a.py')!r}, {str(tmp_path / 'nope.py')!r})\n"
        "print(r, len(w), 'not a regular file' in str(w[0].message))\n"
    )
    out = _first_line(code)
    assert out == "False 1 True"


def test_step_kernel_imports_uncached_without_the_hook() -> None:
    """The fallback the step kernel really takes: decorated with cache=False (numba's NullCache)."""
    code = (
        "import warnings\n"
        "warnings.simplefilter('ignore')\n"
        "from numba.core import caching\n"
        "del caching._CacheLocator\n"
        "from tractor_gym import step_kernel\n"
        "print(step_kernel._CACHED, type(step_kernel.env_step._cache).__name__)\n"
    )
    out = _first_line(code)
    assert out == "False NullCache"
