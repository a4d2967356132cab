"""The task distributions behind a reset without options (npprl.envs.tasks)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from npprl import ENV_ID
from npprl.baselines.pi import PIController
from npprl.envs import mdp, scenarios, tasks
from npprl.envs.core import HeatupConfig, HeatupCore
from npprl.envs.rollout import run_episodes, summarize
from npprl.envs.vector import HeatupVectorEnv
from npprl.plant import PlantParams


def _draws(n: int) -> list[dict]:
    rng = np.random.default_rng(7)
    return [tasks.whole(rng, PlantParams()) for _ in range(n)]


def test_whole_covers_the_reachable_task_and_only_holdable_targets() -> None:
    draws = _draws(2000)
    limits = np.array([d.get("heatup_rate_limit_c_per_h", np.nan) for d in draws])
    limited = limits[~np.isnan(limits)]
    assert abs(len(limited) / len(draws) - tasks.RATE_LIMIT_SHARE) < 0.04
    assert tasks.RATE_LIMITS_C_PER_H[0] <= limited.min() < 22.0
    assert 53.0 < limited.max() <= tasks.RATE_LIMITS_C_PER_H[1]
    targets = [d["target"] for d in draws] + [
        t for d in draws for _, t in d.get("target_schedule", [])
    ]
    assert all(mdp.target_problem(*t.values()) is None for t in targets)
    p = np.array([t["pressure_kgcm2"] for t in targets])
    temps = np.array([t["temperature_c"] for t in targets])
    assert p.max() > 42 and p.min() < 21 and temps.min() < 103 and temps.max() > 177
    assert np.mean((p > 35) & (temps > 170)) > 0.02  # Table 1's final conditions are in it
    steady = [d["initial_condition"] for d in draws if "initial_condition" in d]
    assert 0.45 < len(steady) / len(draws) < 0.55 and all(s["steady"] for s in steady)
    assert max(s["level_pct"] for s in steady) > 75  # the cooldown's start (80%) is near
    scheduled = [d["target_schedule"] for d in draws if "target_schedule" in d]
    assert 0.25 < len(scheduled) / len(draws) < 0.35
    times = [t for s in scheduled for t, _ in s]
    assert min(times) >= 1800 and max(times) <= 16200
    assert {len(s) for s in scheduled} == {1, 2}


def test_same_seed_same_episode_and_paper_is_unchanged() -> None:
    a, _ = HeatupVectorEnv(num_envs=6, task="whole").reset(seed=3)
    b, _ = HeatupVectorEnv(num_envs=6, task="whole").reset(seed=3)
    assert all(a[k].tobytes() == b[k].tobytes() for k in a)
    paper, _ = HeatupVectorEnv(num_envs=6).reset(seed=3)
    explicit, _ = HeatupVectorEnv(num_envs=6, task="paper").reset(seed=3)
    assert all(paper[k].tobytes() == explicit[k].tobytes() for k in paper)
    assert paper["desired_goal"].tobytes() != a["desired_goal"].tobytes()
    # options given: the task draws nothing, the episode is the one asked for
    core = HeatupCore(1, HeatupConfig(task="whole"))
    target = {"pressure_kgcm2": 30.0, "level_pct": 50.0, "temperature_c": 150.0}
    core.reset_one(0, np.random.default_rng(0), {"target": target})
    assert core.targets[0].tolist() == [30.0, 50.0, 150.0] and core.schedules[0] == []


def test_a_start_the_plant_cannot_settle_into_is_drawn_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 60 °C: the RHR cannot remove the RCP heat there (settle says infeasible)
    impossible = {"pressure_kgcm2": 22.0, "level_pct": 30.0, "temperature_c": 60.0}
    calls = {"n": 0}
    real = tasks.whole

    def first_impossible(
        rng: np.random.Generator, params: PlantParams, targets: mdp.TargetSampler, share: float
    ) -> dict:
        calls["n"] += 1
        options = real(rng, params, targets, share)
        if calls["n"] == 1:
            options["initial_condition"] = impossible | {"steady": True}
        return options

    core = HeatupCore(1, HeatupConfig(task="whole"))
    monkeypatch.setattr(tasks, "whole", first_impossible)
    core.reset_one(0, np.random.default_rng(0), None)
    assert calls["n"] == 2 and core.values()[0, 2] > 90.0


def test_bad_task_is_refused_by_name() -> None:
    known = r"\['paper', 'whole', 'wide', 'wide-limits'\]"
    with pytest.raises(ValueError, match=rf"task = 'nope': use one of {known}"):
        gym.make(ENV_ID, task="nope")


def test_the_environment_contract_holds_and_pi_reaches_the_whole_task() -> None:
    check_env(gym.make(ENV_ID, task="whole").unwrapped, skip_render_check=True)
    # the PI is told each episode's heat-up-rate limit, as an operator knows the tech spec
    seeds = list(range(40_000, 40_024))
    draws = [tasks.whole(np.random.default_rng(s), PlantParams()) for s in seeds]
    limits = [d.get("heatup_rate_limit_c_per_h") for d in draws]
    assert any(limits) and not all(limits)
    episodes = [
        run_episodes(PIController(None, limit), [s], [d])[0]
        for s, d, limit in zip(seeds, draws, limits, strict=True)
    ]
    assert summarize(episodes)["success_rate"] >= 0.95


def test_wide_draws_level_targets_up_to_80_and_pi_reaches_them() -> None:
    """cooldown-b holds its start's 80% level: a target ``whole`` never draws, ``wide`` does;
    every other part of an episode is drawn as ``whole``'s."""
    cooldown_b = scenarios.get("cooldown-b").options(np.random.default_rng(0))["target"]
    levels = {name: drawn[0].level_pct for name, drawn in tasks.DRAWN_TASKS.items()}
    assert not levels["whole"][0] <= cooldown_b["level_pct"] <= levels["whole"][1]
    assert levels["wide"][0] <= cooldown_b["level_pct"] <= levels["wide"][1]
    rng = np.random.default_rng(7)
    draws = [tasks.whole(rng, PlantParams(), tasks.WIDE_TARGETS) for _ in range(2000)]
    targets = [d["target"] for d in draws] + [
        t for d in draws for _, t in d.get("target_schedule", [])
    ]
    assert all(mdp.target_problem(*t.values()) is None for t in targets)
    level = np.array([t["level_pct"] for t in targets])
    assert level.max() > 78 and level.min() < 21 and 0.2 < np.mean(level > 60) < 0.4
    steady = [d for d in draws if "initial_condition" in d]
    assert 0.45 < len(steady) / len(draws) < 0.55
    a, _ = HeatupVectorEnv(num_envs=4, task="wide").reset(seed=3)
    b, _ = HeatupVectorEnv(num_envs=4, task="wide").reset(seed=3)
    whole, _ = HeatupVectorEnv(num_envs=4, task="whole").reset(seed=3)
    assert all(a[k].tobytes() == b[k].tobytes() for k in a)
    assert a["desired_goal"].tobytes() != whole["desired_goal"].tobytes()
    # the plant can hold what wide adds: the PI reaches targets with the level above 60%
    high = [
        (s, d)
        for s in range(41_000, 41_200)
        if (d := tasks.whole(np.random.default_rng(s), PlantParams(), tasks.WIDE_TARGETS))[
            "target"
        ]["level_pct"]
        > 65
        and "target_schedule" not in d
        and "heatup_rate_limit_c_per_h" not in d
    ][:16]
    assert len(high) == 16
    episodes = run_episodes(PIController(), [s for s, _ in high], [d for _, d in high])
    assert summarize(episodes)["success_rate"] >= 0.9  # 16 of 16 when written


def test_wide_limits_differs_from_wide_only_in_which_episodes_have_a_rate_limit() -> None:
    """Same generator, same draws; only the limit's coin has a higher chance (60%, not 30%)."""
    wide = [
        tasks.whole(np.random.default_rng(s), PlantParams(), tasks.WIDE_TARGETS)
        for s in range(1500)
    ]
    limited = [
        tasks.whole(np.random.default_rng(s), PlantParams(), *tasks.DRAWN_TASKS["wide-limits"])
        for s in range(1500)
    ]
    key = "heatup_rate_limit_c_per_h"
    for a, b in zip(wide, limited, strict=True):
        assert {k: v for k, v in a.items() if k != key} == {k: v for k, v in b.items() if k != key}
        assert key not in a or b[key] == a[key]  # limited in wide: limited alike in wide-limits
    share = np.mean([key in d for d in limited])
    assert abs(share - tasks.LIMITED_RATE_LIMIT_SHARE) < 0.04
    env = HeatupVectorEnv(num_envs=64, task="wide-limits", observe_rate_limit=True)
    env.reset(seed=5)
    assert 0.4 < np.mean(~np.isnan(env.core.rate_limits)) < 0.8
