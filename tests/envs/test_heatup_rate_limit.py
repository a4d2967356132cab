"""The optional heat-up-rate limit: a named violation that ends the episode with the
constraint reward, exactly when the RCS rise over the last hour passes the limit."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import npprl  # noqa: F401  (registers the environment)
from npprl.envs.core import HeatupConfig
from npprl.envs.mdp import VIOLATION_REWARD, compute_reward

HEAT = np.array([0.0, 0.0, 0.0, -1.0, -0.4], dtype=np.float32)  # RHR Hx closed: ~40 °C/h
OPTIONS = {
    "initial_condition": "paper-50",
    "target": {"pressure_kgcm2": 25.0, "level_pct": 50.0, "temperature_c": 170.0},
}


def run(limit: float | None, steps: int = 120) -> list[dict[str, Any]]:
    env = gym.make("npprl/Heatup-v1", heatup_rate_limit_c_per_h=limit)
    obs, _ = env.reset(seed=7, options=OPTIONS)
    out = []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(HEAT)
        out.append(
            {
                "rise": float(env.unwrapped.plant.temperature_rise_last_hour_c[0]),  # type: ignore[attr-defined]
                "reward": reward,
                "terminated": terminated,
                "info": info,
                "obs": obs,
                "env": env,
            }
        )
        if terminated or truncated:
            break
    return out


def test_fires_when_the_hourly_rise_passes_the_limit_and_not_before() -> None:
    steps = run(28.0)
    last = steps[-1]
    assert last["terminated"] and last["info"]["violation"] == "heatup_rate"
    assert last["rise"] > 28.0
    assert all(s["rise"] <= 28.0 and s["info"]["violation"] is None for s in steps[:-1])
    assert last["info"]["reward_terms"]["constraint"] == VIOLATION_REWARD


def test_just_above_the_largest_rise_never_fires_and_changes_nothing() -> None:
    free = run(None, steps=60)
    largest = max(s["rise"] for s in free)
    assert largest > 28.0  # the same drive would have broken the 28 °C/h limit
    limited = run(largest + 1e-6, steps=60)
    assert len(limited) == len(free)
    assert all(s["info"]["violation"] is None for s in limited)
    for a, b in zip(free, limited, strict=True):  # the limit only watches
        assert a["reward"] == b["reward"]
        assert np.array_equal(a["obs"]["achieved_goal"], b["obs"]["achieved_goal"])


def test_compute_reward_keeps_the_violation_under_relabelled_goals() -> None:
    last = run(28.0)[-1]
    env, obs, info = last["env"], last["obs"], last["info"]
    assert env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == (
        pytest.approx(last["reward"])
    )
    # a relabelled goal (the achieved one): objectives met, the -10 stays
    goal = obs["achieved_goal"][None]
    relabelled = compute_reward(goal, goal, np.array([info]))
    assert relabelled.shape == (1,)
    assert relabelled[0] == pytest.approx(0.1 + 30.0 + VIOLATION_REWARD)
    assert compute_reward(obs["achieved_goal"], obs["achieved_goal"]) == pytest.approx(30.1)


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), 1e6, "28"])
def test_bad_limits_are_refused_with_the_range(bad: Any) -> None:
    with pytest.raises(ValueError, match=r"heatup_rate_limit_c_per_h .*\[1.0, 200.0\]"):
        HeatupConfig(heatup_rate_limit_c_per_h=bad)


def test_v0_keeps_the_npprl_0_1_plant_and_v1_is_the_revised_one() -> None:
    with pytest.warns(DeprecationWarning, match="out of date"):  # Gymnasium's own notice
        old = gym.make("npprl/Heatup-v0").unwrapped.plant.params[0]  # type: ignore[attr-defined]
    new = gym.make("npprl/Heatup-v1").unwrapped.plant.params[0]  # type: ignore[attr-defined]
    assert not old.backup_heaters_staged and new.backup_heaters_staged


def run_option(limit: Any, steps: int = 120, **env_kwargs: Any) -> list[dict[str, Any]]:
    """As ``run``, the limit given for the episode (reset option) instead of the env."""
    env = gym.make("npprl/Heatup-v1", observe_rate_limit=True, **env_kwargs)
    obs, _ = env.reset(seed=7, options={**OPTIONS, "heatup_rate_limit_c_per_h": limit})
    out = [{"obs": obs, "rise": 0.0, "info": None}]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(HEAT)
        rise = float(env.unwrapped.plant.temperature_rise_last_hour_c[0])  # type: ignore[attr-defined]
        out.append({"obs": obs, "rise": rise, "info": info})
        if terminated or truncated:
            break
    return out


def test_a_limit_for_one_episode_fires_as_the_environments_and_its_margin_is_observed() -> None:
    by_env = run(28.0)
    by_option = run_option(28.0)[1:]
    assert len(by_option) == len(by_env)  # the same step ends the episode
    assert by_option[-1]["info"]["violation"] == "heatup_rate"
    for s in by_option:
        assert s["obs"]["observation"].shape == (9,)
        margin = float(s["obs"]["observation"][-1])
        assert margin == pytest.approx(np.clip((28.0 - s["rise"]) / 10.0, -10, 10), abs=1e-5)
    assert by_option[-1]["obs"]["observation"][-1] < 0.0  # past the limit: negative room


def test_without_a_limit_the_margin_is_its_ceiling_and_the_next_reset_drops_the_limit() -> None:
    env = gym.make("npprl/Heatup-v1", observe_rate_limit=True, observe_devices=True)
    obs, _ = env.reset(seed=1, options={**OPTIONS, "heatup_rate_limit_c_per_h": 30.0})
    assert obs["observation"].shape == (14,) and obs["observation"][-1] == pytest.approx(3.0)
    assert env.observation_space["observation"].contains(obs["observation"])
    obs, _ = env.reset(seed=1, options=OPTIONS)  # an episode without the option: no limit
    assert obs["observation"][-1] == 10.0
    for _ in range(90):  # past 28 °C in an hour, and nothing ends the episode
        obs, _, terminated, _, _ = env.step(HEAT)
        assert not terminated and obs["observation"][-1] == 10.0
    assert env.unwrapped.plant.temperature_rise_last_hour_c[0] > 28.0  # type: ignore[attr-defined]
    # the env's own limit is what an episode without the option runs under
    limited = gym.make("npprl/Heatup-v1", observe_rate_limit=True, heatup_rate_limit_c_per_h=40.0)
    obs, _ = limited.reset(seed=1, options=OPTIONS)
    assert obs["observation"][-1] == pytest.approx(4.0)
    obs, _ = limited.reset(seed=1, options={**OPTIONS, "heatup_rate_limit_c_per_h": None})
    assert obs["observation"][-1] == 10.0  # None for the episode: off


@pytest.mark.parametrize("bad", [0.0, float("inf"), "28", True])
def test_bad_episode_limits_are_refused_with_the_range(bad: Any) -> None:
    env = gym.make("npprl/Heatup-v1")
    with pytest.raises(ValueError, match=r"heatup_rate_limit_c_per_h .*\[1.0, 200.0\]"):
        env.reset(seed=0, options={**OPTIONS, "heatup_rate_limit_c_per_h": bad})


def test_observe_rate_limit_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="observe_rate_limit = 'yes'"):
        gym.make("npprl/Heatup-v1", observe_rate_limit="yes")
