"""``python -m baselines.learned screen``: an episode that failed (an agent that raised or ran
over its time budget) is a clear error, never a KeyError deep in the summary."""

from __future__ import annotations

import pytest
from agents_for_tests import StraightAgent

from baselines.training.screen import screen


class RaisingAgent(StraightAgent):
    name = "raising"

    def act(self, obs, info):
        raise RuntimeError("broken on purpose")


def test_a_failed_episode_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match=r"1 of 1 episodes failed, e.g. index 0: act: .*broken on purpose"):
        screen({"raising": RaisingAgent()}, [0])


def test_paired_spread_reads_both_returns_of_each_episode(tmp_path, capsys) -> None:
    """The spread before pairing is that of train_return + base_return, after it of
    train_return, per block of episodes; a run without the columns is a clear error (exit 2)."""
    import json

    import numpy as np

    from baselines.training.screen import main

    mon = tmp_path / "run" / "monitor"
    mon.mkdir(parents=True)
    rng = np.random.default_rng(0)
    base = rng.normal(-10.0, 5.0, 40)  # the scenarios' spread
    gain = rng.normal(0.1, 0.5, 40)  # what the policy adds
    lines = ['#{"t_start": 0}', "r,l,t,is_success,train_return,base_return"]
    lines += [f"-1,900,{k},True,{g},{b}" for k, (g, b) in enumerate(zip(gain, base, strict=True))]
    (mon / "batched.monitor.csv").write_text("\n".join(lines) + "\n")
    assert main(["paired-spread", str(tmp_path / "run"), "--blocks", "2"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["episodes"] for r in rows] == [[0, 20], [20, 40], [0, 40]]
    assert rows[-1]["std_before"] == pytest.approx(np.std(gain + base), abs=1e-3)
    assert rows[-1]["std_after"] == pytest.approx(np.std(gain), abs=1e-3)
    assert rows[-1]["ratio"] > 5
    (mon / "batched.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n-1,900,1\n')
    assert main(["paired-spread", str(tmp_path / "run")]) == 2
    assert "train_return" in capsys.readouterr().err
