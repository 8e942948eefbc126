"""Packaging: the wheel holds every module and config file and builds without setuptools warnings;
constraints.txt pins what the results depend on, agrees with pyproject's ranges, and leaves the
rest free (so rl-zoo3, sb3-contrib, torchrl, skrl and tensorboard install beside the project)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "tractor_gym", "baselines", "configs")


def constraints() -> dict[str, Version]:
    pins: dict[str, Version] = {}
    for raw in (ROOT / "constraints.txt").read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([^\s;]+)", line)
        assert m, f"constraints.txt: not a 'name==version' pin: {raw!r}"
        name = canonicalize_name(m.group(1))
        assert name not in pins, f"constraints.txt pins {name} twice"
        pins[name] = Version(m.group(2))
    return pins


def requirements() -> list[Requirement]:
    proj = PYPROJECT["project"]
    reqs = [Requirement(r) for r in proj["dependencies"]]
    for extra in proj["optional-dependencies"].values():
        reqs += [Requirement(r) for r in extra]
    return [r for r in reqs if canonicalize_name(r.name) != "tractor-gym"]


def extra(name: str) -> set[str]:
    return {
        canonicalize_name(Requirement(r).name)
        for r in PYPROJECT["project"]["optional-dependencies"][name]
    }


# ------------------------------------------------------------------------------ constraints
def test_constraints_pin_the_result_stack_and_leave_the_rest_free() -> None:
    pins = constraints()
    for name in (
        "numpy", "scipy", "osqp", "pymunk", "shapely", "pyyaml", "gymnasium",
        "stable-baselines3", "cloudpickle", "matplotlib", "rl-zoo3", "sb3-contrib",
    ):  # fmt: skip
        assert name in pins, f"constraints.txt does not pin {name}"
    # torch is the user's (CPU/GPU build); these clashed with rl-zoo3 or carry no result
    for name in ("torch", "python-dateutil", "rich", "tqdm", "protobuf", "requests"):
        assert name not in pins, f"constraints.txt pins {name}: leave it to pip"
    # no full freeze: a pin is a declared dependency, a model-file format or Ray's telemetry set
    declared = {canonicalize_name(r.name) for r in requirements()}
    extra_ok = {"cloudpickle", "rl-zoo3", "sb3-contrib"}
    stray = {n for n in pins if n not in declared | extra_ok and not n.startswith("opentelemetry-")}
    assert not stray, f"constraints.txt pins packages the project does not declare: {sorted(stray)}"


def test_constraints_satisfy_the_declared_ranges() -> None:
    pins = constraints()
    for req in requirements():
        name = canonicalize_name(req.name)
        if name in pins:
            assert req.specifier.contains(pins[name], prereleases=True), (
                f"constraints.txt {name}=={pins[name]} is outside pyproject's {req}"
            )


def test_installed_requirements_agree_with_the_pins() -> None:
    """No installed distribution (rl-zoo3's typepy, matplotlib, ...) requires a version of a
    pinned package that the pin excludes (python-dateutil==4.0.0 vs typepy's <3 was one)."""
    from importlib.metadata import distributions

    from packaging.markers import default_environment

    pins = constraints()
    env = default_environment()
    dists = {
        canonicalize_name(d.metadata["Name"]): d for d in distributions() if d.metadata["Name"]
    }
    extras: dict[str, set[str]] = {name: {""} for name in dists}  # the extras someone asks for

    def active(name: str) -> list[Requirement]:
        reqs = [Requirement(t) for t in dists[name].requires or []]
        return [
            r for r in reqs
            if r.marker is None or any(r.marker.evaluate({**env, "extra": e}) for e in extras[name])
        ]  # fmt: skip

    changed = True
    while changed:  # pytablewriter asks for typepy[datetime], whose extra needs python-dateutil<3
        changed = False
        for name in dists:
            for r in active(name):
                dep = canonicalize_name(r.name)
                if dep in extras and not set(r.extras) <= extras[dep]:
                    extras[dep] |= set(r.extras)
                    changed = True
    clashes = []
    for name in dists:
        for req in active(name):
            dep = canonicalize_name(req.name)
            if dep in pins and not req.specifier.contains(pins[dep], prereleases=True):
                clashes.append(f"{name} requires {req}, pinned {pins[dep]}")
    assert not clashes, clashes


def test_extras_carry_the_progress_bar_and_the_zoo() -> None:
    assert {"stable-baselines3", "torch", "tqdm", "rich"} <= extra("rl")
    assert {"rl-zoo3", "sb3-contrib", "requests"} <= extra("zoo")
    assert "tractor-gym[rl]" in PYPROJECT["project"]["optional-dependencies"]["zoo"]


def test_license_is_spdx() -> None:
    proj = PYPROJECT["project"]
    assert proj["license"] == "MIT" and proj["license-files"] == ["LICENSE"]
    assert not any(c.startswith("License ::") for c in proj.get("classifiers", []))
    (req,) = [Requirement(r) for r in PYPROJECT["build-system"]["requires"]]
    # PEP 639 license expressions need setuptools >= 77
    assert req.name == "setuptools" and not req.specifier.contains("76.1.0")


# ----------------------------------------------------------------------------------- wheel
BUILD = r"""
import json, sys, warnings
import setuptools.build_meta as backend
from setuptools.warnings import InformationOnly
out = {}
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    out["wheel"] = backend.build_wheel(sys.argv[1])
    out["editable"] = backend.build_editable(sys.argv[2])
out["warnings"] = [
    f"{w.category.__name__}: {str(w.message).strip().splitlines()[0]}"
    for w in caught
    # setuptools' own notice on every editable install with a package-dir mapping
    if not issubclass(w.category, InformationOnly)
]
print(json.dumps(out))
"""

CHECK_INSTALLED = r"""
import importlib, json, sys
import gymnasium as gym
import tractor_gym
from tractor_gym._resources import config_dir
zoo = importlib.import_module("tractor_gym.configs.zoo.ppo")
env = gym.make("TractorAvoid-v0", config={"vehicle": "df2204", "split": "train"})
obs, info = env.reset(seed=7)
print(json.dumps({
    "tractor_gym": tractor_gym.__file__, "config_dir": str(config_dir()),
    "zoo_keys": sorted(zoo.hyperparams), "obs_shape": list(obs.shape),
}))
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("pkg")
    src = tmp / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    for name in SOURCES:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)
        else:
            shutil.copy2(p, src / name)
    proc = subprocess.run(
        [sys.executable, "-c", BUILD, str(tmp / "dist"), str(tmp / "editable")],
        cwd=src,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["wheel_path"] = tmp / "dist" / out["wheel"]
    out["tmp"] = tmp
    out["log"] = proc.stdout + proc.stderr
    return out


def test_wheel_and_editable_build_without_setuptools_warnings(built) -> None:
    assert built["warnings"] == [], "\n".join(built["warnings"])
    assert "is absent from the `packages` configuration" not in built["log"]
    assert "deprecated" not in built["log"].lower()


def test_wheel_holds_every_module_and_config_file(built) -> None:
    with zipfile.ZipFile(built["wheel_path"]) as whl:
        names = set(whl.namelist())
        meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
        metadata = whl.read(meta).decode()
    want = set()
    for p in (ROOT / "configs").rglob("*"):
        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc":
            want.add("tractor_gym/configs/" + p.relative_to(ROOT / "configs").as_posix())
    for pkg in ("tractor_gym", "baselines"):
        want |= {p.relative_to(ROOT).as_posix() for p in (ROOT / pkg).rglob("*.py")}
    assert "tractor_gym/configs/zoo/ppo.yml" in want
    missing = sorted(want - names)
    assert not missing, f"not in the wheel (add the package to pyproject's list): {missing}"
    tops = {n.split("/", 1)[0] for n in names if not n.split("/", 1)[0].endswith(".dist-info")}
    assert tops == {"tractor_gym", "baselines"}
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert "License-Expression: MIT" in metadata
    assert "Provides-Extra: zoo" in metadata


def test_installed_wheel_finds_its_configs(built) -> None:
    """Installed from the wheel (no source tree), the package reads its configs and the zoo's
    ``-conf tractor_gym.configs.zoo.ppo`` module from the install."""
    target = built["tmp"] / "site"
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--no-compile"]
    proc = subprocess.run(
        [*pip, "--target", str(target), str(built["wheel_path"])],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    env = dict(os.environ, PYTHONPATH=str(target))
    proc = subprocess.run(
        [sys.executable, "-c", CHECK_INSTALLED],
        cwd=built["tmp"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(got["tractor_gym"]).is_relative_to(target)
    assert Path(got["config_dir"]) == target / "tractor_gym" / "configs"
    assert got["zoo_keys"] == ["TractorAvoid-v0"]
    assert len(got["obs_shape"]) == 1 and got["obs_shape"][0] > 0
