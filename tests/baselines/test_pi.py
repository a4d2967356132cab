from __future__ import annotations

import numpy as np
import pytest

from npprl.baselines.pi import PIController, PIGains
from npprl.envs.rollout import run_episodes

START = {"pressure_kgcm2": 30.0, "level_pct": 50.0, "temperature_c": 120.0, "steady": True}


def test_pi_meets_a_simple_target_within_tolerance() -> None:
    target = {"pressure_kgcm2": 28.0, "level_pct": 55.0, "temperature_c": 128.0}
    (episode,) = run_episodes(PIController(), [0], [{"initial_condition": START, "target": target}])
    assert episode.success and episode.violation is None
    final = episode.final_info
    assert final["pressure_kgcm2"] == pytest.approx(28.0, abs=1.0)
    assert final["level_pct"] == pytest.approx(55.0, abs=2.0)
    assert final["temperature_c"] == pytest.approx(128.0, abs=3.0)
    assert episode.first_met_s["all"] is not None and episode.first_met_s["all"] < 3 * 3600


def test_pressure_setpoint_is_held_inside_the_pt_curve() -> None:
    """At 80 °C the PT curve allows ~33.7 kg/cm²: a 35 kg/cm² target is chased only to the
    margin below it. (The loop can still overshoot that margin: its violation rate is
    measured in docs/results.md, not assumed away here.)"""
    pi = PIController()
    obs_like = {
        "achieved_goal": np.array(
            [(30.0 - 27.5) / 7.5, 0.5, (80.0 - 145.0) / 35.0], dtype=np.float32
        ),
        "desired_goal": np.array(
            [(35.0 - 27.5) / 7.5, 0.5, (180.0 - 145.0) / 35.0], dtype=np.float32
        ),
        "observation": np.zeros(8, dtype=np.float32),
    }
    action = pi(obs_like)
    assert action.shape == (5,)
    # error is clamped to (33.8 - 1.5) - 30 = 2.3 kg/cm², so the heater is not saturated
    heater = (action[2] + 1) / 2
    assert 0.0 < heater < 1.0
    unclamped = PIController(PIGains(pt_margin_kgcm2=-100.0))(obs_like)
    assert unclamped[2] > action[2]  # without the clamp it pushes harder


def test_anti_windup_stops_the_integral_at_saturation() -> None:
    pi = PIController(PIGains())
    obs = {
        "achieved_goal": np.array([[0.0, -1.0, 0.0]], dtype=np.float32),  # level 20%
        "desired_goal": np.array([[0.0, 1.0, 0.0]], dtype=np.float32),  # target 60%
        "observation": np.zeros((1, 8), dtype=np.float32),
    }
    for _ in range(200):
        action = pi(obs)
    assert action[0, 0] == pytest.approx(1.0)  # charging saturated open
    assert pi.integral[0, 1] < 1.0  # and its integral did not run away
