"""``benchmarks/bound_rows.py``: bad arguments and inconsistent runs are refused (exit 2, one line
naming the culprit) before any comparison."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest


def _bound_rows():
    """``benchmarks/bound_rows.py`` (not a package) loaded by path, without touching sys.path."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bound_rows.py"
    spec = importlib.util.spec_from_file_location("bound_rows", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(tmp: Path, name: str, recs: list[dict]) -> str:
    d = tmp / name
    d.mkdir()
    (d / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return str(d)


def _rec(agent: str, index: int, error: str | None = None) -> dict:
    return {"agent": agent, "index": index, "split": "test", "realism": "field", "error": error}


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--seeds", "a,nope"], "--seeds: no (non-error) episodes of ['nope']"),
        (["--seeds", "a", "--refs", "rpq"], "--refs: no (non-error) episodes of 'rpq'"),
        (["--seeds", "a", "--refs", "", "--ref-row", "x=a,zzz"], "--ref-row x: no (non-error) episodes of ['zzz']"),
        (["--seeds", "a", "--refs", "", "--ref-row", "x"], "--ref-row 'x' is not LABEL=a,b,c"),
        (["--seeds", "b"], "--seeds: no (non-error) episodes of ['b']"),  # b has only an error episode
    ],
)
def test_unknown_names_are_refused_naming_them(
    tmp_path: Path, capsys: pytest.CaptureFixture, args: list[str], needle: str
) -> None:
    run = _run(tmp_path, "r", [_rec("a", 0), _rec("b", 0, error="boom")])
    assert _bound_rows().main([run, *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_an_agents_index_in_two_runs_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    r1 = _run(tmp_path, "r1", [_rec("a", 0), _rec("a", 1)])
    r2 = _run(tmp_path, "r2", [_rec("a", 1), _rec("rpp", 1)])
    assert _bound_rows().main([r1, r2, "--seeds", "a"]) == 2
    err = capsys.readouterr().err.strip()
    assert "agent 'a' index 1 is in both" in err and r1 in err and r2 in err
