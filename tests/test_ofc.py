"""OFC layers, conflict test and side rules (paper section 2.1.2)."""

import math

import numpy as np
import pytest

from tractor_gym.planning.ofc import obstacle_feature_circles, side_name, track_frame, with_side
from tractor_gym.scenario import Obstacle


def _ofcs(obstacles, heading=0.0, length=60.0, **kw):
    a = np.array([1.0, -2.0])
    b = a + length * np.array([math.cos(heading), math.sin(heading)])
    args = dict(work_width=3.0, body_width=2.913, safety_margin=0.5, worked_side="left")
    args.update(kw)
    return obstacle_feature_circles(obstacles, np.array([a, b]), **args)


def _at(s, d, heading=0.0, r=0.5):
    a = np.array([1.0, -2.0])
    c = a + s * np.array([math.cos(heading), math.sin(heading)]) + d * np.array(
        [-math.sin(heading), math.cos(heading)])
    return Obstacle.circle(c, r)


def test_layers_circle():
    (o,) = _ofcs([_at(30, 0.0)])
    assert o.inner_radius == pytest.approx(0.5)
    assert o.middle_radius == pytest.approx(0.5 + 1.5)  # half the 3 m working width
    assert o.outer_radius == pytest.approx(2.5)
    assert o.conflicts


def test_middle_uses_body_when_wider():
    (o,) = _ofcs([_at(30, 0.0)], work_width=2.0)
    assert o.middle_radius == pytest.approx(0.5 + 2.913 / 2)


def test_layers_polygon_min_enclosing_circle():
    sq = Obstacle.polygon([[29, -1], [31, -1], [31, 1], [29, 1]])
    (o,) = _ofcs([sq])
    assert o.inner_radius == pytest.approx(math.sqrt(2))
    assert o.center == pytest.approx((30.0, 0.0))


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.4, math.pi])
def test_offsets_in_track_frame(heading):
    (o,) = _ofcs([_at(25.0, -1.7, heading)], heading=heading)
    assert o.s_along_m == pytest.approx(25.0)
    assert o.offset_m == pytest.approx(-1.7)
    tf = track_frame((1.0, -2.0), heading, np.array([o.center]))[0]
    assert tf == pytest.approx([25.0, -1.7])


def test_conflict_threshold():
    near, far = _ofcs([_at(30, 2.49), _at(30, 2.51)])
    assert near.conflicts and not far.conflicts
    assert "no conflict" in far.side_reason
    # the clearance term widens the conflict test when the safety margin is small
    (o,) = _ofcs([_at(30, 2.1)], safety_margin=0.0, clearance_m=0.2)
    assert o.conflicts


def test_no_conflict_beyond_track_ends():
    ahead, behind = _ofcs([_at(65.0, 0.0), _at(-4.0, 0.0)])
    assert not ahead.conflicts and not behind.conflicts


@pytest.mark.parametrize("worked,expected", [("left", -1), ("right", 1)])
def test_centre_in_working_track_goes_to_unworked_side(worked, expected):
    (o,) = _ofcs([_at(30, 1.2)], worked_side=worked)
    assert o.side == expected
    assert "un-worked" in o.side_reason


@pytest.mark.parametrize("offset,expected", [(2.0, -1), (-2.0, 1)])
def test_outside_working_track_inferior_arc(offset, expected):
    # whichever side is worked, the inferior arc is away from the centre
    for worked in ("left", "right"):
        (o,) = _ofcs([_at(30, offset)], worked_side=worked)
        assert o.side == expected
        assert "inferior arc" in o.side_reason


def test_with_side_and_names():
    (o,) = _ofcs([_at(30, 0.0)])
    o2 = with_side(o, 1, "boundary closes the right")
    assert o2.side == 1 and o2.side_reason.startswith("boundary") and o.side == -1
    assert side_name(1) == "left" and side_name(-1) == "right"
    with pytest.raises(ValueError, match="side"):
        side_name(0)
    d = o.to_dict()
    assert d["side"] == "right" and d["inner_radius"] == pytest.approx(0.5)


@pytest.mark.parametrize("kw,field", [({"work_width": 0.0}, "work_width"),
                                      ({"safety_margin": -1.0}, "safety_margin"),
                                      ({"worked_side": "up"}, "worked_side"),
                                      ({"clearance_m": -0.1}, "clearance_m")])
def test_bad_arguments(kw, field):
    with pytest.raises(ValueError, match=field):
        _ofcs([_at(30, 0.0)], **kw)
