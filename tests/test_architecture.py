"""The floors as a checked contract (docs/CONVENTIONS.md): the import-linter contracts of
pyproject.toml hold, and they fail on a planted cycle and on a planted upward import (imports
inside functions included); no module imports another's private name; no first-party import
hides in a function in ``baselines/``; size limits of ``baselines/``."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("tractor_gym", "baselines")
MAX_FUNCTION_LINES = 120
MAX_MODULE_LINES = 700
ACYCLIC = "No import cycle"  # the acyclic_siblings contract


def _lint_imports(root: Path) -> tuple[int, dict[str, str]]:
    """Run ``lint-imports`` on the tree at ``root`` (its own pyproject.toml, its packages first
    on the path); returns the exit code and each contract's name -> KEPT / BROKEN."""
    exe = Path(sys.executable).with_name("lint-imports")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "importlinter.cli"]
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.run(
        [*cmd, "--no-cache", "--no-logo", "pyproject.toml"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    out = " ".join(proc.stdout.split())  # rich wraps long contract names over lines
    status = dict(re.findall(r"([A-Za-z][^\n]*?) (KEPT|BROKEN)(?= |$)", out))
    return proc.returncode, {k.split("---- ")[-1].strip(): v for k, v in status.items()}


def _copy_tree(dst: Path) -> Path:
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, dst / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    return dst


def _plant(path: Path, line: str) -> None:
    """Append a function whose body imports ``line`` (an import hidden in a function)."""
    with path.open("a") as fh:
        fh.write(f"\n\ndef _planted():  # a test plants this\n    {line}\n")


def _broken(status: dict[str, str]) -> set[str]:
    return {name for name, s in status.items() if s == "BROKEN"}


def _contract(status: dict[str, str], start: str) -> str:
    names = [n for n in status if n.startswith(start)]
    assert len(names) == 1, (start, status)
    return names[0]


# ------------------------------------------------------------------------------ import contract
def test_the_import_contract_holds() -> None:
    code, status = _lint_imports(ROOT)
    assert len(status) == 11, status  # every contract of pyproject.toml ran
    assert code == 0 and not _broken(status), status


def test_the_contract_fails_on_a_planted_cycle(tmp_path: Path) -> None:
    """geometry and vehicle share floor 1 (``:``: either may import the other), so only the
    acyclic contract sees a cycle between them; a cycle inside baselines.evaluation breaks the
    acyclic contract and its layers."""
    root = _copy_tree(tmp_path)
    _plant(root / "tractor_gym/geometry.py", "from tractor_gym.vehicle import load_vehicle")
    code, status = _lint_imports(root)
    assert code != 0
    assert _broken(status) == {_contract(status, ACYCLIC)}, status

    root = _copy_tree(tmp_path / "b")
    _plant(root / "baselines/evaluation/episodes.py", "from baselines.evaluation.workers import evaluate")
    code, status = _lint_imports(root)
    assert code != 0
    assert _broken(status) == {
        _contract(status, ACYCLIC),
        _contract(status, "baselines.evaluation:"),
    }, status



@pytest.mark.parametrize(
    ("module", "line", "contracts"),
    [
        # floor 0 reaching up to floor 3 (render imports nothing: no cycle, only the floor)
        ("tractor_gym/limits.py", "import tractor_gym.render", ["tractor_gym floors"]),
        ("tractor_gym/render.py", "from baselines.evaluation import stats", ["tractor_gym never"]),
        # inside planning: the verification reaching up to the planner (a cycle as well)
        (
            "tractor_gym/planning/verify.py",
            "from tractor_gym.planning.planner import plan",
            ["tractor_gym.planning:", ACYCLIC],
        ),
        # inside agents: the base reaching up to the plugins (which import nothing: no cycle)
        (
            "baselines/agents/base.py",
            "from baselines.agents.plugins import load_plugin_agent",
            ["baselines.agents:"],
        ),
        # the agents reaching up to evaluation's stats: a cycle of the two packages as well
        (
            "baselines/agents/base.py",
            "from baselines.evaluation.stats import iqm",
            ["baselines packages", ACYCLIC],
        ),
        # evaluation reaching up to training's config
        (
            "baselines/evaluation/rundir.py",
            "from baselines.training.config import parse_seeds",
            ["baselines packages", ACYCLIC],
        ),
    ],
)
def test_the_contract_fails_on_a_planted_upward_import(
    tmp_path: Path, module: str, line: str, contracts: list[str]
) -> None:
    root = _copy_tree(tmp_path)
    _plant(root / module, line)
    code, status = _lint_imports(root)
    assert code != 0
    assert _broken(status) == {_contract(status, c) for c in contracts}, status


# ----------------------------------------------------------------------------- module sources
def _sources(*packages: str) -> list[Path]:
    return sorted(p for pkg in packages for p in (ROOT / pkg).rglob("*.py"))


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _first_party(name: str | None) -> bool:
    return bool(name) and name.split(".")[0] in PACKAGES


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_name_imports(path: Path, me: str | None = None) -> list[str]:
    """``from m import _x``, ``import m._x`` and ``m._x`` (``m`` a first-party module bound by
    an import) in ``path`` (module ``me``), where ``m`` is another module (a package may use its
    own private modules, as import-linter's private_modules contract says)."""
    me = me or _module_name(path)
    tree = ast.parse(path.read_text())
    bad, modules = [], {}

    def private_module_elsewhere(dotted: str) -> bool:
        parts = dotted.split(".")
        for i, part in enumerate(parts):
            if _private(part):  # a private module: only its parent package may import it
                parent = ".".join(parts[:i])
                return not (me == parent or me.startswith(parent + "."))
        return False

    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and _first_party(node.module):
            for a in node.names:
                full = f"{node.module}.{a.name}"
                if private_module_elsewhere(full) or (_private(a.name) and node.module != me):
                    bad.append(f"{path.name}:{node.lineno} from {node.module} import {a.name}")
                modules[a.asname or a.name] = full
        elif isinstance(node, ast.Import):
            for a in node.names:
                if _first_party(a.name):
                    if private_module_elsewhere(a.name):
                        bad.append(f"{path.name}:{node.lineno} import {a.name}")
                    modules[a.asname or a.name.split(".")[0]] = a.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in modules
            and _private(node.attr)
        ):
            bad.append(f"{path.name}:{node.lineno} {node.value.id}.{node.attr}")
    return bad


def test_no_module_imports_another_modules_private_name() -> None:
    bad = [b for p in _sources(*PACKAGES) for b in private_name_imports(p)]
    assert not bad, bad


def test_the_private_name_check_catches_one(tmp_path: Path) -> None:
    p = tmp_path / "baselines" / "x.py"
    p.parent.mkdir()
    p.write_text(
        "from baselines.evaluation.rundir import _now\nimport baselines.agents.sb3_io as s\n"
        "from tractor_gym import _resources\n\ndef f():\n    return s._import('a:b')\n"
    )
    found = [b.split(" ", 1)[1] for b in private_name_imports(p, "baselines.x")]
    assert found == [
        "from baselines.evaluation.rundir import _now",
        "from tractor_gym import _resources",
        "s._import",
    ]


HEAVY = ("torch", "stable_baselines3", "sb3_contrib", "ray", "matplotlib", "torchrl")


def imports_heavy_at_module_level(module: str) -> bool:
    """Whether ``module`` (first-party) imports an optional heavy dependency at its top level."""
    path = ROOT / (module.replace(".", "/") + ".py")
    if not path.is_file():
        return False
    for node in ast.parse(path.read_text()).body:
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        if any(n.split(".")[0] in HEAVY for n in names):
            return True
    return False


def function_level_first_party_imports(path: Path) -> list[str]:
    """First-party imports inside functions (the way a cycle gets hidden; the contract sees them
    anyway). Optional heavy dependencies (torch, SB3, Ray, matplotlib, torchrl) may be imported
    there to keep start-up light, and so may a first-party module that imports one of them at
    its top level (``baselines.training.progress``: SB3), with a comment saying so."""
    bad = []
    lines = path.read_text().splitlines()
    for fn in ast.walk(ast.parse(path.read_text())):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and _first_party(node.module):
                above = lines[node.lineno - 2] if node.lineno > 1 else ""
                if imports_heavy_at_module_level(node.module) and "heavy" in above:
                    continue
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} from {node.module}")
            elif isinstance(node, ast.Import) and any(_first_party(a.name) for a in node.names):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} import {node.names[0].name}")
    return sorted(set(bad))


def test_no_first_party_import_inside_a_function_in_baselines() -> None:
    bad = [b for p in _sources("baselines") for b in function_level_first_party_imports(p)]
    assert not bad, bad


def _function_lengths(path: Path) -> list[tuple[str, int]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            out.append((f"{path.relative_to(ROOT)}:{node.lineno} {node.name}", node.end_lineno - first + 1))
    return out


def test_baselines_size_limits() -> None:
    long_modules = {
        str(p.relative_to(ROOT)): n
        for p in _sources("baselines")
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    }
    long_functions = {
        name: n for p in _sources("baselines") for name, n in _function_lengths(p) if n > MAX_FUNCTION_LINES
    }
    assert not long_modules, f"modules over {MAX_MODULE_LINES} lines: {long_modules}"
    assert not long_functions, f"functions over {MAX_FUNCTION_LINES} lines: {long_functions}"


def test_every_baselines_package_is_packaged_and_says_its_floor() -> None:
    """Each package of baselines/ has an ``__init__.py`` whose docstring names its floor and
    what it may import, and is listed in pyproject.toml (the wheel: tests/test_packaging.py)."""
    pyproject = (ROOT / "pyproject.toml").read_text()
    for d in sorted(p for p in (ROOT / "baselines").iterdir() if p.is_dir() and p.name != "__pycache__"):
        init = d / "__init__.py"
        assert init.is_file(), f"{d} is not a package"
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        assert "floor" in doc.lower() and "Imports:" in doc, f"{init}: docstring names no floor"
        assert f'"baselines.{d.name}"' in pyproject, f"baselines.{d.name} not in pyproject packages"
