"""Every example in docs/scenarios.md loads (and plans) as the page says."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tractor_gym.limits import LIMITS
from tractor_gym.planning import plan
from tractor_gym.scenario import _TOP_KEYS, load_scenario

DOC = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.M | re.S)


def blocks(lang: str) -> list[tuple[str, str]]:
    return [
        (info.strip(), body) for kind, info, body in FENCE.findall(DOC.read_text()) if kind == lang
    ]


def test_doc_has_the_examples_it_promises() -> None:
    assert len(blocks("yaml")) >= 6
    assert [name for name, _ in blocks("csv")] == ["mission.csv"]


@pytest.mark.parametrize("i", range(len(blocks("yaml"))))
def test_yaml_example_loads_and_plans(tmp_path, i) -> None:
    for name, body in blocks("csv"):
        (tmp_path / name).write_text(body)
    _, body = blocks("yaml")[i]
    path = tmp_path / f"example{i}.yaml"
    path.write_text(body)
    scen = load_scenario(path)
    result = plan(scen)
    assert result.status == "ok", result.reason
    assert scen == load_scenario(scen.save(tmp_path / f"again{i}.yaml"))


def test_doc_tables_name_every_key_and_limit() -> None:
    text = DOC.read_text()
    for key in _TOP_KEYS:
        assert f"| `{key}` |" in text, key
    for name in LIMITS.__dataclass_fields__:
        assert f"| `{name}` |" in text, name


def test_utm_example_uses_a_local_frame(tmp_path) -> None:
    body = next(b for _, b in blocks("yaml") if "utm-field" in b)
    (tmp_path / "u.yaml").write_text(body)
    scen = load_scenario(tmp_path / "u.yaml")
    assert scen.origin == (500012.0, 4420005.0)
    assert scen.track.start.tolist() == [0.25, 0.5]
    assert scen.to_dict()["track"]["start"] == [500012.25, 4420005.5]


def test_defaults_in_the_key_table(tmp_path) -> None:
    body = next(b for _, b in blocks("yaml") if b.startswith("track: {start: [0, 0]"))
    (tmp_path / "m.yaml").write_text(body)
    scen = load_scenario(tmp_path / "m.yaml")
    assert (scen.vehicle, scen.work_width, scen.speed, scen.safety_margin) == (
        "df2204",
        3.0,
        1.0,
        0.5,
    )
    assert scen.obstacles == () and scen.name == "m"
