"""The operator reward: Eq. 10 minus a cost on moving the devices, HER-consistent."""

from __future__ import annotations

import numpy as np
import pytest

from npprl.envs import mdp
from npprl.envs.core import HeatupConfig, HeatupCore
from tests.envs.helpers import make

HOLD_TARGET = {"pressure_kgcm2": 27.0, "level_pct": 50.0, "temperature_c": 120.0}


def _core(reward: str) -> HeatupCore:
    core = HeatupCore(1, HeatupConfig(reward=reward))
    core.reset_one(0, np.random.default_rng(0), {"initial_condition": "paper-50"})
    return core


def test_paper_reward_is_untouched() -> None:
    paper, operator = _core("paper"), _core("operator")
    rng = np.random.default_rng(1)
    for _ in range(5):
        a = rng.uniform(-1, 1, (1, 5))
        r_paper = paper.step(a).reward
        r_operator = operator.step(a).reward
        assert "device_cost" not in paper.infos()[0]
        cost = operator.infos()[0]["device_cost"]
        assert cost > 0 and r_operator[0] == pytest.approx(r_paper[0] - cost)


def test_cost_is_travel_and_reversals() -> None:
    core = _core("operator")
    start = core.plant.setpoints.copy()
    hold = mdp.actions_from_setpoints(start)
    core.step(hold)
    assert core.device_cost[0] == pytest.approx(0.0, abs=1e-6)  # nothing moved
    opened = start.copy()
    opened[0, 3] = min(start[0, 3] + 0.4, 1.0)  # RHR Hx valve opened
    core.step(mdp.actions_from_setpoints(opened))
    travel = abs(opened[0, 3] - start[0, 3])
    assert core.device_cost[0] == pytest.approx(mdp.TRAVEL_COST * travel, rel=1e-5)
    core.step(mdp.actions_from_setpoints(start))  # and closed again: a reversal
    expected = mdp.TRAVEL_COST * travel + mdp.REVERSAL_COST
    assert core.device_cost[0] == pytest.approx(expected, rel=1e-5)
    core.step(mdp.actions_from_setpoints(start))  # holding after a reversal costs nothing
    assert core.device_cost[0] == pytest.approx(0.0, abs=1e-6)


def test_her_relabelling_gives_the_reward_the_env_gave() -> None:
    env = make(reward="operator", observe_devices=True)
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(2)
    for _ in range(30):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 5))
        relabelled = mdp.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert float(relabelled) == pytest.approx(reward, abs=1e-9)
        other_goal = obs["achieved_goal"]  # HER: the goal it reached; the cost stays
        assert float(mdp.compute_reward(obs["achieved_goal"], other_goal, info)) == (
            pytest.approx(30.1 - info["device_cost"], abs=1e-9)
        )
        if terminated or truncated:
            obs, _ = env.reset()
    batch = np.array([{"device_cost": 1.5}, {}, {"device_cost": 0.25}], dtype=object)
    goals = np.zeros((3, 3), dtype=np.float32)
    np.testing.assert_allclose(
        mdp.compute_reward(goals, goals, batch), 30.1 - np.array([1.5, 0.0, 0.25])
    )


def test_bad_reward_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"reward = 'quiet': use one of \['paper', 'operator'\]"):
        make(reward="quiet")


def test_the_device_cost_weight_scales_travel_and_reversals_and_her_keeps_it() -> None:
    one = _core("operator")
    heavy = HeatupCore(1, HeatupConfig(reward="operator", device_cost_weight=10.0))
    heavy.reset_one(0, np.random.default_rng(0), {"initial_condition": "paper-50"})
    rng = np.random.default_rng(3)
    for _ in range(6):  # random moves: travel and reversals both
        a = rng.uniform(-1, 1, (1, 5))
        r_one, r_heavy = one.step(a).reward[0], heavy.step(a).reward[0]
        cost = one.infos()[0]["device_cost"]
        assert heavy.infos()[0]["device_cost"] == pytest.approx(10.0 * cost, rel=1e-12)
        assert r_heavy == pytest.approx(r_one - 9.0 * cost, abs=1e-9)
    env = make(reward="operator", observe_devices=True, device_cost_weight=10.0)
    obs, _ = env.reset(seed=5)
    obs, reward, *_, info = env.step(rng.uniform(-1, 1, 5))
    assert float(mdp.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)) == (
        pytest.approx(reward, abs=1e-9)
    )
    for bad in (-1.0, 101.0, float("nan")):
        with pytest.raises(ValueError, match="device_cost_weight"):
            make(reward="operator", device_cost_weight=bad)


def test_a_preset_names_a_bad_device_cost_weight_and_the_environments_range() -> None:
    from npprl.agents import FAST
    from npprl.envs.core import DEVICE_COST_WEIGHT_RANGE

    for bad in (-1.0, 101.0):
        with pytest.raises(ValueError, match=rf"preset fast: device_cost_weight = {bad}: allowed"):
            FAST.replace(device_cost_weight=bad)
    assert FAST.replace(device_cost_weight=DEVICE_COST_WEIGHT_RANGE[1]).device_cost_weight == 100.0


def test_the_heat_spray_cost_charges_heater_and_spray_at_once_and_her_keeps_it() -> None:
    """``heat_spray_cost``: the device cost gains that weight times the lesser of the heater
    and spray setpoints, nothing when either is off, and relabelled rewards carry it."""
    one = _core("operator")
    hot = HeatupCore(1, HeatupConfig(reward="operator", heat_spray_cost=3.0))
    hot.reset_one(0, np.random.default_rng(0), {"initial_condition": "paper-50"})
    for heater, spray in ((1.0, 0.5), (0.2, 0.9), (0.0, 1.0), (0.7, 0.0)):
        a = mdp.actions_from_setpoints([[0.5, 0.5, heater, 0.5, spray]])
        r_one, r_hot = one.step(a).reward[0], hot.step(a).reward[0]
        extra = 3.0 * min(heater, spray)
        cost = one.infos()[0]["device_cost"]
        assert hot.infos()[0]["device_cost"] == pytest.approx(cost + extra, abs=1e-6)
        assert r_hot == pytest.approx(r_one - extra, abs=1e-6)
    env = make(reward="operator", observe_devices=True, heat_spray_cost=3.0)
    obs, _ = env.reset(seed=5)
    obs, reward, *_, info = env.step(mdp.actions_from_setpoints([0.5, 0.5, 0.8, 0.5, 0.6]))
    assert float(mdp.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)) == (
        pytest.approx(reward, abs=1e-9)
    )
    for bad in (-1.0, 21.0, float("nan")):
        with pytest.raises(ValueError, match=r"heat_spray_cost = .*allowed"):
            make(reward="operator", heat_spray_cost=bad)
