"""Command line: tractor-gym plan."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tractor_gym.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]


def test_plan_builtin_writes_json_and_png(tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    rc = main(["plan", "paper", "--out", str(out), "--plot", str(png)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "plan paper: ok" in text and "max curvature" in text and "min clearance" in text
    data = json.loads(out.read_text())
    assert {"status", "reason", "samples", "diagnostics", "ofcs", "detours"} <= set(data)
    assert data["status"] == "ok"
    assert set(data["samples"]) == {"x", "y", "heading", "curvature", "s"}
    assert len(data["samples"]["x"]) == len(data["samples"]["s"]) > 1000
    assert data["diagnostics"]["max_curvature"] <= data["diagnostics"]["curvature_limit"]
    assert data["detours"][0]["initial"]["key_points"].keys() == {"G", "H", "E", "F", "J", "I"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_plan_scenario_file_and_settings(tmp_path, capsys):
    rc = main(["plan", str(ROOT / "configs/scenarios/paper-platform.yaml"), "--set",
               "rounding=tangent", "--set", "knot_spacing_m=1.5"])
    assert rc == 0
    assert "ok" in capsys.readouterr().out


def _write(tmp_path, text, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = """track: {start: [0, 0], end: [60, 0]}
work_width: 3.0
worked_side: left
obstacles:
  - circle: {center: [30, 0], radius: 0.5}
vehicle: df2204
speed: 1.0
"""


@pytest.mark.parametrize("text,needle", [
    (GOOD.replace("speed: 1.0", "sped: 1.0"), "sped"),
    (GOOD.replace("radius: 0.5", "radius: -0.5"), "radius"),
])
def test_bad_file_exits_2_with_message(tmp_path, capsys, text, needle):
    rc = main(["plan", str(_write(tmp_path, text))])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and "Traceback" not in err


def test_missing_file_and_unknown_name(capsys):
    assert main(["plan", "no/such/file.yaml"]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["plan", "papr"]) == 2
    assert "did you mean 'paper'" in capsys.readouterr().err
    assert main(["plan", "paper", "--set", "knot_spacing=2"]) == 2
    assert "knot_spacing_m" in capsys.readouterr().err


def test_infeasible_exits_1(tmp_path, capsys):
    text = GOOD.replace("center: [30, 0]", "center: [6.5, 0]")
    rc = main(["plan", str(_write(tmp_path, text, "near.yaml"))])
    out = capsys.readouterr().out
    assert rc == 1 and "infeasible" in out and "reason" in out


def test_usage_errors_return_codes(capsys):
    assert main([]) == 2
    assert main(["bogus"]) == 2
    assert "plan" in COMMANDS


def test_subprocess_no_traceback(tmp_path):
    bad = _write(tmp_path, GOOD.replace("radius: 0.5", "radius: -1"))
    proc = subprocess.run([sys.executable, "-m", "tractor_gym.cli", "plan", str(bad)],
                          capture_output=True, text=True, cwd=ROOT,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 2
    assert "obstacles[0].circle.radius" in proc.stderr and "Traceback" not in proc.stderr
