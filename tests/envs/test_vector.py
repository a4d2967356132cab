"""Batched environments: equal to single environments, autoreset, SB3 contract."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC, HerReplayBuffer

from npprl.agents.vec_env import SB3HeatupVecEnv
from npprl.envs.core import HeatupConfig, HeatupCore
from npprl.envs.vector import HeatupVectorEnv
from tests.envs.helpers import make

N = 4
SEED = 11
STEPS = 70  # with max_episode_steps = 25: truncations and autoresets included


def _single_runs(actions: np.ndarray, max_steps: int) -> list[list[tuple]]:
    """Each sub-env i as a single env seeded SEED + i, resetting on its own ends."""
    runs = []
    for i in range(N):
        env = gym.make("npprl/Heatup-v1", max_episode_steps=max_steps)
        obs, _ = env.reset(seed=SEED + i)
        rows = [(obs, 0.0, False, False)]
        pending_reset = False
        for a in actions[:, i]:
            if pending_reset:  # next-step autoreset: this action is ignored
                obs, _ = env.reset()
                rows.append((obs, 0.0, False, False))
                pending_reset = False
                continue
            obs, r, term, trunc, _ = env.step(a)
            rows.append((obs, r, term, trunc))
            pending_reset = term or trunc
        runs.append(rows)
    return runs


def test_make_vec_uses_the_batched_entry_point() -> None:
    envs = gym.make_vec("npprl/Heatup-v1", num_envs=N, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, HeatupVectorEnv)
    assert envs.unwrapped.batch.max_episode_steps == 360
    obs, info = envs.reset(seed=0)
    assert obs["observation"].shape == (N, 8) and obs["desired_goal"].shape == (N, 3)
    assert info["target"]["pressure_kgcm2"].shape == (N,) and info["_target"].all()
    assert envs.observation_space.contains(obs)


def test_batched_equals_single_with_the_same_seeds() -> None:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (STEPS, N, 5))
    envs = HeatupVectorEnv(num_envs=N, max_episode_steps=25)
    obs, _ = envs.reset(seed=SEED)
    batched = [[(({k: v[i] for k, v in obs.items()}), 0.0, False, False)] for i in range(N)]
    for a in actions:
        obs, r, term, trunc, _ = envs.step(a)
        for i in range(N):
            batched[i].append(({k: v[i] for k, v in obs.items()}, r[i], term[i], trunc[i]))
    singles = _single_runs(actions, 25)
    assert sum(row[3] for run in singles for row in run) >= N  # truncations happened
    for i in range(N):
        assert len(batched[i]) == len(singles[i])
        for b, s in zip(batched[i], singles[i], strict=True):
            for key in ("observation", "achieved_goal", "desired_goal"):
                assert b[0][key].tobytes() == s[0][key].tobytes()
            assert (float(b[1]), bool(b[2]), bool(b[3])) == (float(s[1]), s[2], s[3])


def test_sb3_vecenv_terminal_observation_and_truncation() -> None:
    venv = SB3HeatupVecEnv(num_envs=N, max_episode_steps=25)
    venv.seed(SEED)
    obs = venv.reset()
    rng = np.random.default_rng(0)
    singles = [make(max_episode_steps=25) for _ in range(N)]
    single_obs = [env.reset(seed=SEED + i)[0] for i, env in enumerate(singles)]
    for i in range(N):
        assert obs["desired_goal"][i].tobytes() == single_obs[i]["desired_goal"].tobytes()
    seen_truncation = False
    for _ in range(STEPS):
        a = rng.uniform(-1, 1, (N, 5)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(a)
        assert rewards.dtype == np.float32
        for i, env in enumerate(singles):
            s_obs, s_r, s_term, s_trunc, _ = env.step(a[i])
            assert rewards[i] == np.float32(s_r)
            assert dones[i] == (s_term or s_trunc)
            if dones[i]:
                term_obs = infos[i]["terminal_observation"]
                assert term_obs["achieved_goal"].tobytes() == s_obs["achieved_goal"].tobytes()
                assert infos[i]["TimeLimit.truncated"] == (s_trunc and not s_term)
                seen_truncation |= infos[i]["TimeLimit.truncated"]
                s_obs, _ = env.reset()
            assert obs["achieved_goal"][i].tobytes() == s_obs["achieved_goal"].tobytes()
    assert seen_truncation


def test_sb3_vecenv_compute_reward_and_set_target() -> None:
    venv = SB3HeatupVecEnv(num_envs=2)
    obs = venv.reset()
    r = venv.env_method(
        "compute_reward", obs["achieved_goal"], obs["desired_goal"], [{}] * 2, indices=[0]
    )[0]
    assert r.shape == (2,)
    venv.env_method("set_target", pressure_kgcm2=30.0, indices=[1])
    assert venv.core.targets[1, 0] == 30.0
    with pytest.raises(AttributeError, match="no method 'fly'"):
        venv.env_method("fly")
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]


def test_sb3_her_trains_on_the_batched_env() -> None:
    """The contract HER relies on: a few hundred steps of SAC + HerReplayBuffer run."""
    venv = SB3HeatupVecEnv(num_envs=2, max_episode_steps=20)
    model = SAC(
        "MultiInputPolicy",
        venv,
        replay_buffer_class=HerReplayBuffer,
        learning_starts=60,
        batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=200)
    assert model.replay_buffer.size() > 0


def test_bad_batched_actions_are_refused() -> None:
    envs = HeatupVectorEnv(num_envs=3)
    envs.reset(seed=0)
    bad = np.zeros((3, 5))
    bad[2, 0] = np.nan
    with pytest.raises(ValueError, match="charging of env 2"):
        envs.step(bad)
    with pytest.raises(ValueError, match=r"expected \(3, 5\)"):
        envs.step(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="num_envs = 0"):
        HeatupVectorEnv(num_envs=0)


def test_a_step_returns_one_frozen_result_that_observation_and_infos_come_from() -> None:
    core = HeatupCore(2, HeatupConfig(observe_devices=True, reward="operator"))
    for i in range(2):
        core.reset_one(i, np.random.default_rng(i), None)
    result = core.step(np.full((2, 5), 0.3))
    assert result.reading is core.now()  # computed once: reading again reads nothing new
    assert core.observation()["observation"] is result.reading.features
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.reward = np.zeros(2)  # type: ignore[misc]
    infos = core.infos()
    assert infos == result.reading.infos()
    expected = [sum(i["reward_terms"].values()) - i["device_cost"] for i in infos]
    np.testing.assert_allclose(result.reward, expected, rtol=0, atol=1e-12)
    kept = {k: getattr(result.reading, k).copy() for k in ("values", "targets", "time_s")}
    core.set_target(0, level_pct=41.0)
    core.step(np.zeros((2, 5)))
    for name, value in kept.items():  # a result does not change when the batch moves on
        np.testing.assert_array_equal(getattr(result.reading, name), value)
    assert not result.truncated.any()


def test_the_reading_follows_a_changed_heatup_rate_limit() -> None:
    core = HeatupCore(1, HeatupConfig(observe_rate_limit=True))
    core.reset_one(0, np.random.default_rng(0), {"heatup_rate_limit_c_per_h": 30.0})
    assert core.observation()["observation"][0, -1] == pytest.approx(3.0)
    core.rate_limits[0] = 40.0  # nothing else changed: the cache must still see it
    assert core.observation()["observation"][0, -1] == pytest.approx(4.0)
