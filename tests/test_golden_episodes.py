"""Golden episodes: a few seeded TractorAvoid-v0 episodes against values recorded once.

The guard behind "episodes unchanged" in the default suite (``benchmarks/compare_episodes.py``
compares 240 whole episodes bit for bit across two trees; this compares five, against
constants). The episodes (``test`` split, the seeded random actions of ``compare_episodes.py``)
cover both action modes, field and realistic, a success, an off-path end, two collisions and a
boundary end. The constants were printed by this file run as a script (``PYTHONPATH=. python
tests/test_golden_episodes.py``) on s4-kfix (8df7527 plus the input-check fix); the same script
with 3ef5426's tree (the commit before the fused step, ``git archive 3ef5426``) on PYTHONPATH
printed the same text. Tolerance: relative 1e-7 (absolute 1e-10 near zero), not bit equality:
the constants come from an AMD EPYC with this image's glibc, and a libm that rounds one
transcendental differently (another CPU's code path, another glibc) moves a closed-loop episode
by rounding errors that the loop can amplify; any change to a formula moves these values by far
more. Discrete outcomes (termination, collision, success, counts) are compared exactly. Not
checked on an Intel CPU: if this fails there with only float differences, loosen the tolerance
rather than re-record.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

# (realism, action_type, max_lateral_error_m or None, episode); index = seed = episode
EPISODES = [
    ("field", "pursuit", None, 9),  # success
    ("field", "pursuit", None, 12),  # collision (terminal)
    ("field", "steering", None, 6),  # off path
    ("realistic", "steering", 50.0, 1),  # boundary
    ("realistic", "steering", 50.0, 4),  # collision
]
STEPS = (1, 40)  # step values recorded at these steps and at the last one


def play(realism: str, action_type: str, wide: float | None, ep: int) -> dict[str, Any]:
    """The episode's final metrics and, at STEPS and the last step, reward, t_s, true pose."""
    cfg: dict[str, Any] = {"split": "test", "realism": realism, "action_type": action_type}
    if wide is not None:
        cfg["max_lateral_error_m"] = wide
    env = TractorAvoidEnv(config=cfg, plan_store=False)
    rng = np.random.default_rng(1000 * ep + 7)
    env.reset(seed=ep, options={"index": ep % 20})
    base = rng.uniform(-0.5, 0.5, 2)
    noise = (0.0, 0.3, 1.0)[ep % 3]
    steps: dict[str, list[float]] = {}
    n = 0
    while True:
        a = np.clip(base + noise * rng.standard_normal(2), -1, 1).astype(np.float32)
        _, r, te, tr, info = env.step(a)
        n += 1
        if n in STEPS or te or tr:
            key = "last" if (te or tr) else str(n)
            steps[key] = [float(r), float(info["t_s"]), *map(float, info["true_pose"])]
        if te or tr:
            break
    env.close()
    metrics = {
        k: v for k, v in info["episode_metrics"].items()
        if isinstance(v, (bool, int, float, str))
    }
    return {"metrics": metrics, "steps": steps}


def _same(want: Any, got: Any) -> bool:
    if isinstance(want, float) and not isinstance(want, bool):
        if math.isnan(want):
            return isinstance(got, float) and math.isnan(got)
        return math.isclose(got, want, rel_tol=1e-7, abs_tol=1e-10)
    return type(got) is type(want) and got == want


@pytest.mark.parametrize("episode", range(len(EPISODES)))
def test_golden_episode(episode: int) -> None:
    got = play(*EPISODES[episode])
    want = GOLDEN[episode]
    assert got["metrics"].keys() == want["metrics"].keys()
    bad = {k: (v, got["metrics"][k]) for k, v in want["metrics"].items()
           if not _same(v, got["metrics"][k])}
    assert not bad, f"{EPISODES[episode]}: metrics (want, got) {bad}"
    assert got["steps"].keys() == want["steps"].keys()
    for k, row in want["steps"].items():
        assert all(_same(w, g) for w, g in zip(row, got["steps"][k], strict=True)), (
            f"{EPISODES[episode]} step {k}: want {row}, got {got['steps'][k]}"
        )


nan = math.nan  # as the recorded constants spell it

# printed by this file as a script (above); the same on 3ef5426
GOLDEN: list[dict[str, Any]] = [{'metrics': {'lateral_mean_cm': 41.12942838863059,
              'lateral_rmse_cm': 54.38341650474673,
              'lateral_max_cm': 125.04448113659524,
              'lateral_p95_cm': 115.5638974548921,
              'detour_lateral_mean_cm': 56.63854851614296,
              'detour_lateral_rmse_cm': 65.13843150759567,
              'detour_lateral_max_cm': 125.04448113659524,
              'detour_lateral_p95_cm': 120.04865137669884,
              'heading_rms_rad': 0.16171809856084365,
              'heading_max_rad': 0.289387388680856,
              'heading_min_rad': -0.289387388680856,
              'heading_max_signed_rad': 0.28633731275363195,
              'collisions': 0,
              'collision': False,
              'first_collision_time_s': nan,
              'success': True,
              'reached_end': True,
              'termination': 'success',
              'duration_s': 27.700000000000003,
              'mean_speed_mps': 1.5585457569715184,
              'nominal_speed_mps': 1.1914224437673266,
              'nominal_duration_s': 37.34880029232666,
              'min_clearance_m': 1.8319332607873273,
              'path_length_m': 43.17171746811106,
              'track_length_m': 41.889454125904635,
              'reference_length_m': 44.49819891606167,
              'extra_distance_m': 1.2822633422064271,
              'steering_effort_rps': 0.04393276472710954,
              'steer_min_rad': -0.18393286020696162,
              'steer_max_rad': 0.3121361612921221,
              'actions_clipped': 0,
              'steps': 277,
              'scenario_id': 'test/9',
              'true_slip_bias_rad': -0.015359721930369183,
              'true_slip_walk_sigma_rad': 0.0035903438068245162,
              'true_dead_time_s': 0.4,
              'true_steer_tau_s': 0.4415402944001193,
              'true_steer_rate_max_rps': 0.5592781273508763,
              'true_gnss_sigma_m': 0.015858368111761736,
              'true_gnss_tau_s': 22.456009566650536},
  'steps': {'1': [0.0010780007283451203,
                  0.1,
                  1.5635277153669285,
                  4.133074515434157,
                  0.012150493108599392],
            '40': [-0.0019306260598849988,
                   4.0,
                   7.359193184889369,
                   4.103839773177971,
                   -0.0015002006231086967],
            'last': [2.000441310053,
                     27.700000000000003,
                     43.38507284886866,
                     4.654851010569482,
                     0.029361631165293695]}},
 {'metrics': {'lateral_mean_cm': 44.78480633779002,
              'lateral_rmse_cm': 53.021232654824345,
              'lateral_max_cm': 107.18575426869963,
              'lateral_p95_cm': 103.3189112396319,
              'detour_lateral_mean_cm': 75.10582776545206,
              'detour_lateral_rmse_cm': 78.66224857692777,
              'detour_lateral_max_cm': 107.18575426869963,
              'detour_lateral_p95_cm': 106.69127577407056,
              'heading_rms_rad': 0.11117462313215663,
              'heading_max_rad': 0.3532229948169743,
              'heading_min_rad': -0.10975519596088823,
              'heading_max_signed_rad': 0.3532229948169743,
              'collisions': 1,
              'collision': True,
              'first_collision_time_s': 28.720000000000002,
              'success': False,
              'reached_end': False,
              'termination': 'collision',
              'duration_s': 28.8,
              'mean_speed_mps': 1.0560918026020574,
              'nominal_speed_mps': 0.9900542886705135,
              'nominal_duration_s': 60.95742370399588,
              'min_clearance_m': 0.0,
              'path_length_m': 30.415443914939253,
              'track_length_m': 57.14808803067505,
              'reference_length_m': 60.35115876444674,
              'extra_distance_m': -26.732644115735795,
              'steering_effort_rps': 0.01691876784994702,
              'steer_min_rad': -0.1894729328673335,
              'steer_max_rad': 0.06432985990012198,
              'actions_clipped': 0,
              'steps': 288,
              'scenario_id': 'test/12',
              'true_slip_bias_rad': -0.030764973671767986,
              'true_slip_walk_sigma_rad': 0.0052347468303283184,
              'true_dead_time_s': 0.11,
              'true_steer_tau_s': 0.5723994537824468,
              'true_steer_rate_max_rps': 0.5660854725746383,
              'true_gnss_sigma_m': 0.01329875677336773,
              'true_gnss_tau_s': 16.83480287335263},
  'steps': {'1': [0.0006003957683950798,
                  0.1,
                  0.3940692800861969,
                  -4.06228362036536,
                  -1.9676218439759594],
            '40': [-0.0018141204382055203,
                   4.0,
                   -1.3146594458404126,
                   -7.753591626076956,
                   -1.9609333634665482],
            'last': [-10.003196206754481,
                     28.8,
                     -14.079392256747067,
                     -30.351361128628238,
                     -2.346234100043148]}},
 {'metrics': {'lateral_mean_cm': 97.40082683108012,
              'lateral_rmse_cm': 134.9758122603562,
              'lateral_max_cm': 305.98921758109475,
              'lateral_p95_cm': 275.0415778143535,
              'detour_lateral_mean_cm': nan,
              'detour_lateral_rmse_cm': nan,
              'detour_lateral_max_cm': nan,
              'detour_lateral_p95_cm': nan,
              'heading_rms_rad': 0.3573634753233604,
              'heading_max_rad': 0.6530284760686982,
              'heading_min_rad': 0.0,
              'heading_max_signed_rad': 0.6530284760686982,
              'collisions': 0,
              'collision': False,
              'first_collision_time_s': nan,
              'success': False,
              'reached_end': False,
              'termination': 'off_path',
              'duration_s': 6.800000000000001,
              'mean_speed_mps': 1.5298542866979117,
              'nominal_speed_mps': 1.4732716059932267,
              'nominal_duration_s': 81.31470072715625,
              'min_clearance_m': 10.0,
              'path_length_m': 10.4030091495458,
              'track_length_m': 117.92671605995551,
              'reference_length_m': 119.79863973115609,
              'extra_distance_m': -107.52370691040971,
              'steering_effort_rps': 0.030970138374095724,
              'steer_min_rad': 0.0,
              'steer_max_rad': 0.21059694094385095,
              'actions_clipped': 0,
              'steps': 68,
              'scenario_id': 'test/6',
              'true_slip_bias_rad': 0.012194791225988861,
              'true_slip_walk_sigma_rad': 0.004429673043399194,
              'true_dead_time_s': 0.23,
              'true_steer_tau_s': 0.5100158905030433,
              'true_steer_rate_max_rps': 0.4384858570763039,
              'true_gnss_sigma_m': 0.011639228405082608,
              'true_gnss_tau_s': 28.424515947628926},
  'steps': {'1': [-0.01886608111932306,
                  0.1,
                  -1.4107480528757435,
                  -0.1546048274694654,
                  1.7917683472974515],
            '40': [-0.01192349184143515,
                   4.0,
                   -3.6372477847245164,
                   5.319358132434026,
                   2.1419875872509975],
            'last': [-10.03867975871641,
                     6.800000000000001,
                     -6.494962328754771,
                     8.525465567260385,
                     2.4447968233661497]}},
 {'metrics': {'lateral_mean_cm': 262.92897828017254,
              'lateral_rmse_cm': 369.63365157359385,
              'lateral_max_cm': 832.0616833195724,
              'lateral_p95_cm': 752.0853547795396,
              'detour_lateral_mean_cm': nan,
              'detour_lateral_rmse_cm': nan,
              'detour_lateral_max_cm': nan,
              'detour_lateral_p95_cm': nan,
              'heading_rms_rad': 0.7248615601577615,
              'heading_max_rad': 1.2981443466251221,
              'heading_min_rad': -1.2981443466251221,
              'heading_max_signed_rad': -4.440892098500626e-16,
              'collisions': 1,
              'collision': True,
              'first_collision_time_s': 11.47,
              'success': False,
              'reached_end': False,
              'termination': 'boundary',
              'duration_s': 11.5,
              'mean_speed_mps': 1.420681363687425,
              'nominal_speed_mps': 1.0,
              'nominal_duration_s': 66.87917820033024,
              'min_clearance_m': 0.0,
              'path_length_m': 16.337835682405387,
              'track_length_m': 63.348985040367026,
              'reference_length_m': 66.87917820033024,
              'extra_distance_m': -47.01114935796164,
              'steering_effort_rps': 0.16017242605949567,
              'steer_min_rad': -0.38142487480590465,
              'steer_max_rad': 0.0,
              'actions_clipped': 0,
              'steps': 115,
              'scenario_id': 'test/1',
              'true_slip_bias_rad': 0.017453292519943295,
              'true_slip_walk_sigma_rad': 0.005235987755982988,
              'true_dead_time_s': 0.25,
              'true_steer_tau_s': 0.5,
              'true_steer_rate_max_rps': 0.4,
              'true_gnss_sigma_m': 0.01,
              'true_gnss_tau_s': 10.0},
  'steps': {'1': [-0.01876118142646687,
                  0.1,
                  -1.1585431865841185,
                  1.3410757247411897,
                  2.0876590218850186],
            '40': [-0.030503400356834208,
                   4.0,
                   -3.1828027051176506,
                   6.197705994431702,
                   1.7328180401485846],
            'last': [-10.204944657617945,
                     11.5,
                     -0.07680209334196483,
                     16.27992703372434,
                     0.7895146752598969]}},
 {'metrics': {'lateral_mean_cm': 212.6992987032199,
              'lateral_rmse_cm': 348.9186641833856,
              'lateral_max_cm': 894.1869688599556,
              'lateral_p95_cm': 792.324051931739,
              'detour_lateral_mean_cm': 265.57320327223727,
              'detour_lateral_rmse_cm': 390.1023032405734,
              'detour_lateral_max_cm': 894.1869688599556,
              'detour_lateral_p95_cm': 813.3788894564548,
              'heading_rms_rad': 0.6018026751219971,
              'heading_max_rad': 1.0356919094292172,
              'heading_min_rad': -1.0356919094292172,
              'heading_max_signed_rad': 0.0,
              'collisions': 1,
              'collision': True,
              'first_collision_time_s': 16.87,
              'success': False,
              'reached_end': False,
              'termination': 'collision',
              'duration_s': 16.900000000000002,
              'mean_speed_mps': 1.4030299815202836,
              'nominal_speed_mps': 1.0,
              'nominal_duration_s': 55.44884987235214,
              'min_clearance_m': 0.0,
              'path_length_m': 23.711206687692794,
              'track_length_m': 49.83654207074786,
              'reference_length_m': 55.44884987235214,
              'extra_distance_m': -26.125335383055067,
              'steering_effort_rps': 0.1406058379677079,
              'steer_min_rad': -0.1281323767298852,
              'steer_max_rad': 0.09104874634452483,
              'actions_clipped': 0,
              'steps': 169,
              'scenario_id': 'test/4',
              'true_slip_bias_rad': 0.017453292519943295,
              'true_slip_walk_sigma_rad': 0.005235987755982988,
              'true_dead_time_s': 0.25,
              'true_steer_tau_s': 0.5,
              'true_steer_rate_max_rps': 0.4,
              'true_gnss_sigma_m': 0.01,
              'true_gnss_tau_s': 10.0},
  'steps': {'1': [-0.01014360776938116,
                  0.1,
                  -1.9400149074274964,
                  -3.0313129327628126,
                  0.8912467042435868],
            '40': [-0.016405110268103287,
                   4.0,
                   1.3594615511321844,
                   1.0319246277794312,
                   0.8608142131589612],
            'last': [-10.234230362601773,
                     16.900000000000002,
                     13.65215464054406,
                     14.643427935464889,
                     0.6913582707282045]}}]


if __name__ == "__main__":
    import pprint

    print("GOLDEN = ", end="")
    pprint.pprint([play(*spec) for spec in EPISODES], width=100, sort_dicts=False)
