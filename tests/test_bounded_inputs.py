"""Every file the project reads is bounded (issue 24, items 5 and 6): model directories' YAML and
JSON through the scenario limits (no aliases, no python tags), ``.npz`` archives capped on disk
and in memory with each header checked before its array is allocated, architectures checked
against the stored weights before anything is built, chunked fingerprints, physically absurd
realism refused with its valid range, scenario paths kept inside the scenario's folder and
error messages that quote a file only through a short printable excerpt."""

from __future__ import annotations

import io
import json
import os
import resource
import shutil
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tractor_gym.limits import (
    LIMITS,
    LimitError,
    excerpt,
    read_json_file,
    read_npz,
    read_yaml_file,
)
from tractor_gym.scenario import Track, load_scenario, write_mission_csv
from tractor_gym.vehicle import REALISM_MAX, Realism

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "models").glob("*/TractorAvoid-v0/seed*"))
BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("bcdefgh", "cdefghi")
)


def _npz_member(name: str, shape: tuple, data: bytes, descr: str = "<f8") -> tuple[str, bytes]:
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        hdr, {"descr": descr, "fortran_order": False, "shape": shape}
    )
    return f"{name}.npy", hdr.getvalue() + data


def _write_zip(path: Path, members: list[tuple[str, bytes]]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members:
            z.writestr(name, data)
    return path


# ------------------------------------------------------------------------------------- realism
@pytest.mark.parametrize("field", sorted(set(REALISM_MAX) - {"antenna_offset_m"}))
def test_absurd_realism_is_refused_with_its_range(field):
    with pytest.raises(ValueError, match=rf"realism\.{field} must be in \[0, .*got 1000000000\.0"):
        Realism(**{field: 1e9})
    extra = {"slip_max_rad": 0.1} if field == "slip_walk_sigma_rad" else {}
    Realism(**{field: REALISM_MAX[field] / 2, **extra})  # inside the range: fine


def test_dead_time_1e9_refused_by_the_leaderboard_cli(tmp_path, capsys):
    from baselines.evaluation.leaderboard import main

    rc = main(["--agents", "paper", "--episodes", "1", "--out", str(tmp_path / "o"),
               "--realism", '{"dead_time_s": 1e9}', "--no-progress", "--no-plots"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "dead_time_s" in err[0] and "[0, 5]" in err[0]


def test_antenna_offset_bound():
    with pytest.raises(ValueError, match="antenna_offset_m must be within"):
        Realism(antenna_offset_m=(1e7, 0.0))


# ------------------------------------------------------------------------------- YAML and JSON
def test_yaml_alias_bomb_is_refused_fast(tmp_path):
    p = tmp_path / "env_config.yaml"
    p.write_text(BOMB)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="alias"):
        read_yaml_file(p, "env_config.yaml")
    assert time.perf_counter() - t0 < 2.0


def test_python_tags_and_oversized_files_are_refused(tmp_path):
    p = tmp_path / "config.yaml"
    p.write_text("x: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ValueError, match="cannot parse YAML") as exc:
        read_yaml_file(p, "config.yaml")
    assert "echo pwned" not in str(exc.value)  # no snippet of the file in the message
    big = tmp_path / "agent.json"
    big.write_text(" " * (LIMITS.max_file_bytes + 1))
    with pytest.raises(LimitError, match="max_file_bytes"):
        read_json_file(big, "agent.json")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):  # would block forever
        read_yaml_file(fifo, "config.yaml")


def test_excerpt_is_short_and_printable():
    s = excerpt("PATH=/usr/bin\x00HOME=/root\x00SECRET=" + "x" * 1000)
    assert len(s) <= 4 * LIMITS.max_excerpt_chars + 5 and s.isprintable() and "\x00" not in s and s.endswith("...")


# ------------------------------------------------------------------------------------- npz
@pytest.mark.skipif(not SHIPPED, reason="no shipped models")
def test_read_npz_equals_np_load_on_shipped_files():
    for d in SHIPPED:
        for f in d.glob("*.npz"):
            a, b = read_npz(f, f.name), dict(np.load(f, allow_pickle=False))
            assert sorted(a) == sorted(b)
            for k in a:
                assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), (f, k)


def test_npz_inflating_past_the_cap_is_refused_before_reading(tmp_path):
    """1.4 GB of zeros in a ~1.4 MB archive: refused from the member's declared size."""
    p = tmp_path / "policy.npz"
    hdr = io.BytesIO()
    n = 175_000_000
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False,
                                               "shape": (n,)})  # fmt: skip
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("param/w.npy", "w", force_zip64=True) as fh:
            fh.write(hdr.getvalue())
            chunk = bytes(1 << 24)
            for _ in range(8 * n // len(chunk)):
                fh.write(chunk)
            fh.write(bytes(8 * n % len(chunk)))
    assert p.stat().st_size < 2_000_000
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(LimitError, match="max_npz_uncompressed_bytes"):
        read_npz(p, "policy.npz")
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 100_000  # kB


@pytest.mark.parametrize(
    ("members", "message"),
    [
        ([_npz_member("a", (10_000_000,), bytes(80))], "does not match the member"),
        ([_npz_member("a", (10**12,), bytes(8))], "max_npz_uncompressed_bytes"),
        ([_npz_member("a", (1,), b"\x80\x04K\x01.", descr="|O")], "not numeric"),
        ([("a.npy", b"not an npy file at all")], "not a valid .npy member"),
        ([_npz_member(f"a{i}", (0,), b"") for i in range(LIMITS.max_npz_arrays + 1)],
         "max_npz_arrays"),
    ],
)  # fmt: skip
def test_bad_npz_members_are_refused(tmp_path, members, message):
    p = _write_zip(tmp_path / "x.npz", members)
    with pytest.raises(ValueError, match=message):
        read_npz(p, "policy.npz")


def test_npz_too_large_on_disk_and_not_a_zip(tmp_path):
    p = tmp_path / "big.npz"
    with p.open("wb") as fh:
        fh.truncate(LIMITS.max_npz_bytes + 1)  # sparse: no disk used
    with pytest.raises(LimitError, match="max_npz_bytes"):
        read_npz(p, "policy.npz")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match=r"not a \.npz archive"):
        read_npz(tmp_path / "junk.npz", "policy.npz")


# ------------------------------------------------------------------------------ model dirs
@pytest.fixture()
def model_dir(tmp_path):
    if not SHIPPED:
        pytest.skip("no shipped models")
    d = tmp_path / "m"
    shutil.copytree(SHIPPED[0], d)
    return d


def test_declared_net_arch_is_checked_before_allocation(model_dir):
    from baselines.agents import sb3_io

    meta = json.loads((model_dir / "agent.json").read_text())
    meta["policy_kwargs"]["net_arch"] = [20000, 20000]
    (model_dir / "agent.json").write_text(json.dumps(meta))
    assert (model_dir / "agent.json").stat().st_size < 2048
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ValueError, match=r"net_arch\[0\] = 20000 does not match"):
        sb3_io.load_safe(model_dir)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 200_000  # kB: < 200 MB
    meta["policy_kwargs"]["net_arch"] = {"pi": [64, 64], "vf": [64, 64]}
    meta["action_space"] = {"type": "Discrete", "n": 10**9}
    (model_dir / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="declares at least"):
        sb3_io.load_safe(model_dir)
    meta["policy_kwargs"]["net_arch"] = {"pi": [64, -1], "vf": [64, 64]}
    (model_dir / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"net_arch.pi\[1\] must be an integer >= 1"):
        sb3_io.load_safe(model_dir)


def test_model_dir_alias_bomb_and_python_tag_exit_2(model_dir, tmp_path, capsys):
    from baselines.evaluation.leaderboard import main

    (model_dir / "config.yaml").unlink()
    for text, what in ((BOMB, "alias"), ("a: !!python/name:os.system\n", "cannot parse YAML")):
        (model_dir / "env_config.yaml").write_text(text)
        t0 = time.perf_counter()
        rc = main(["--agents", f"sb3:{model_dir}", "--episodes", "1", "--no-progress",
                   "--no-plots", "--out", str(tmp_path / "o"), "--overwrite"])  # fmt: skip
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and what in err[0], err
        assert time.perf_counter() - t0 < 10


def test_fingerprint_hashes_in_chunks_and_refuses_oversized(model_dir):
    import hashlib

    from baselines.agents import sb3_io

    h = hashlib.sha256()
    for name in ("agent.json", "policy.npz", "vecnormalize.npz"):
        h.update(name.encode() + b"\0" + (model_dir / name).read_bytes())
    assert sb3_io.fingerprint(model_dir) == h.hexdigest()[:12]  # same value as the whole read
    with (model_dir / "policy.npz").open("r+b") as fh:
        fh.truncate(LIMITS.max_npz_bytes + 1)  # a 3 GB policy.npz is not hashed at all
    with pytest.raises(LimitError, match="max_npz_bytes"):
        sb3_io.fingerprint(model_dir)


# ----------------------------------------------------------------------------- scenario paths
def _scenario(tmp_path: Path, csv: str) -> Path:
    d = {
        "name": "s",
        "track": {"csv": csv},
        "worked_side": "left",
        "obstacles": [],
    }
    p = tmp_path / "scen" / "s.yaml"
    p.parent.mkdir(exist_ok=True)
    p.write_text(json.dumps(d))
    return p


def test_scenario_paths_stay_in_the_scenario_folder(tmp_path, monkeypatch):
    monkeypatch.delenv("TRACTOR_GYM_ALLOW_OUTSIDE_PATHS", raising=False)
    track = Track(np.array([[0.0, 0.0], [30.0, 0.0]]), None, None)
    write_mission_csv(track, tmp_path / "outside.csv")
    for csv in ("/proc/self/environ", "../outside.csv", str(tmp_path / "outside.csv")):
        with pytest.raises(ValueError, match="outside the scenario's folder") as exc:
            load_scenario(_scenario(tmp_path, csv))
        assert "PATH=" not in str(exc.value)
    (tmp_path / "scen" / "link.csv").symlink_to(tmp_path / "outside.csv")
    with pytest.raises(ValueError, match="outside the scenario's folder"):
        load_scenario(_scenario(tmp_path, "link.csv"))  # symlinks are followed
    scen = load_scenario(_scenario(tmp_path, "../outside.csv"), allow_outside_paths=True)
    assert scen.track.points.shape == (2, 2)
    monkeypatch.setenv("TRACTOR_GYM_ALLOW_OUTSIDE_PATHS", "1")
    assert load_scenario(_scenario(tmp_path, "../outside.csv")).track == scen.track


def test_scenario_errors_quote_a_short_printable_excerpt(tmp_path, monkeypatch):
    monkeypatch.setenv("TRACTOR_GYM_ALLOW_OUTSIDE_PATHS", "1")
    with pytest.raises(ValueError) as exc:
        load_scenario(_scenario(tmp_path, "/proc/self/environ"))  # allowed, but not a CSV
    msg = str(exc.value)
    assert "PATH=" not in msg or len(msg) < 400
    secret = "TOKEN=" + "s" * 500
    (tmp_path / "scen" / "secret.csv").write_text(f"{secret}\x00,y\n0,0\n1,0\n")
    with pytest.raises(ValueError, match="missing column 'x'") as exc:
        load_scenario(_scenario(tmp_path, "secret.csv"))
    assert "s" * 100 not in str(exc.value) and "\x00" not in str(exc.value)
    (tmp_path / "scen" / "v.csv").write_text(f"x,y\n0,0\n{secret},0\n")
    with pytest.raises(ValueError, match="not a number") as exc:
        load_scenario(_scenario(tmp_path, "v.csv"))
    assert "s" * 100 not in str(exc.value)
