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


# --- exit codes: 0 ok, 1 infeasible / failed episode, 2 bad input or usage, 3 internal error ---
def test_exit_code_table_is_documented(capsys):
    from tractor_gym.cli import EXIT_CODES

    assert sorted(EXIT_CODES) == [0, 1, 2, 3]
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "exit status" in out and "3 internal error" in out and "2 bad input" in out


@pytest.mark.parametrize("argv,needle", [
    (["plan", "paper", "--bogus-flag"], "unrecognized arguments"),
    (["plan"], "scenario"),
    (["demo", "paper", "--speed", "fast"], "invalid float"),
])
def test_argparse_errors_exit_2(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_unwritable_outputs_fail_before_planning(tmp_path, capsys):
    missing = tmp_path / "no" / "such" / "dir"
    assert main(["plan", "paper", "--out", str(missing / "plan.json")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "does not exist" in err and "Traceback" not in err
    assert main(["plan", "paper", "--plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--plot" in err and "is a directory" in err
    assert main(["demo", "paper", "--video", str(missing / "v.mp4")]) == 2
    assert "--video" in capsys.readouterr().err
    assert not missing.exists() and list(tmp_path.iterdir()) == []


def test_scenario_that_is_a_directory_exits_2(tmp_path, capsys):
    assert main(["plan", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "is a directory" in err and "Traceback" not in err


def test_internal_error_exits_3_with_traceback_file(monkeypatch, capsys):
    def boom(args):
        raise RuntimeError("planner exploded")

    help_text, configure, _run = COMMANDS["plan"]
    monkeypatch.setitem(COMMANDS, "plan", (help_text, configure, boom))
    assert main(["plan", "paper"]) == 3
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "internal error" in err and "RuntimeError: planner exploded" in err
    path = Path(err.split("traceback in ", 1)[1].split(";", 1)[0])
    try:
        text = path.read_text()
        assert "Traceback (most recent call last)" in text and "planner exploded" in text
        assert "in boom" in text
    finally:
        path.unlink()


def test_user_errors_never_exit_3(monkeypatch, capsys):
    """ValueError and OSError raised by a command are the user's input: exit 2, no file."""
    for exc in (ValueError("bad key 'x'"), FileNotFoundError(2, "No such file", "a.yaml")):
        def run(args, exc=exc):
            raise exc

        help_text, configure, _run = COMMANDS["plan"]
        monkeypatch.setitem(COMMANDS, "plan", (help_text, configure, run))
        assert main(["plan", "paper"]) == 2
        err = capsys.readouterr().err
        assert "internal error" not in err and "Traceback" not in err and "error:" in err


def test_demo_reports_how_the_episode_ended(capsys):
    assert main(["demo", "paper"]) == 0
    out = capsys.readouterr().out
    assert "episode ended: success" in out and "plan success" not in out
    assert "collisions 0" in out


def test_demo_failed_episode_exits_1(capsys):
    """Half the nominal speed: the end is reached too slowly for a success (score rule 1.0)."""
    assert main(["demo", "paper", "--speed", "0.5"]) == 1
    out = capsys.readouterr().out
    assert "episode ended: " in out and "episode ended: success" not in out


def test_leaderboard_help_has_every_flag_and_its_default(capsys):
    from baselines.evaluation.leaderboard import build_parser
    from baselines.evaluation.leaderboard import main as lb_main

    parser = build_parser()
    for action in parser._actions:
        assert action.help, f"{action.option_strings or action.dest} has no help text"
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for needle in ("--jobs JOBS worker processes (default: 1)", "(default: test)",
                   "(default: results/leaderboard)", "(default: 2000)", "(default: 6)"):
        assert needle in text, needle
    for sub in (["merge", "--help"], ["gallery", "--help"]):
        with pytest.raises(SystemExit):
            lb_main(sub)
        text = capsys.readouterr().out
        assert "(default:" in text and "positional arguments" in text
