"""The ecosystem's usual entry points, called as a new user would: ``gymnasium.make``,
``gymnasium.make_vec``, SB3's ``make_vec_env`` (RL Zoo's path too) and an sb3-contrib
algorithm with HER."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from sb3_contrib import TQC
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from npprl.envs import compute_reward
from npprl.envs.heatup import HeatupEnv
from npprl.envs.vector import HeatupVectorEnv
from npprl.protocol import DECISION_S, EPISODE_STEPS
from npprl.registration import ENV_ID, LEGACY_ENV_ID

STEADY = {"pressure_kgcm2": 30.0, "level_pct": 50.0, "temperature_c": 120.0, "steady": True}


def sb3_make_vec_env(env_id: str, n_envs: int, **kwargs: Any) -> VecEnv:
    """SB3's ``make_vec_env`` with none of our arguments (it asks for "rgb_array", which the
    environment declares): no warning at all."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return make_vec_env(env_id, n_envs=n_envs, **kwargs)


@pytest.mark.parametrize("env_id", [ENV_ID, LEGACY_ENV_ID])
def test_gym_make_runs_a_whole_episode(env_id: str) -> None:
    if env_id == LEGACY_ENV_ID:  # kept to reproduce 0.1, and Gymnasium says v1 is newer
        with pytest.warns(DeprecationWarning, match="Heatup-v0 is out of date"):
            env = gym.make(env_id)
    else:
        env = gym.make(env_id)
    assert isinstance(env.unwrapped, HeatupEnv) and env.render_mode is None
    _, info = env.reset(seed=0, options={"initial_condition": STEADY})
    # v0 is the npprl 0.1 plant: backup banks always on
    assert env.unwrapped.plant.params[0].backup_heaters_staged == (env_id == ENV_ID)
    hold = 2.0 * np.array(list(info["devices"].values())) - 1.0
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(hold)
        steps += 1
    assert truncated and not terminated  # by the registration's TimeLimit
    assert steps == EPISODE_STEPS and info["time_s"] == EPISODE_STEPS * DECISION_S


def test_gym_make_renders_the_operating_record_and_refuses_other_modes() -> None:
    quiet = gym.make(ENV_ID, render_mode=None)  # and no warning
    quiet.reset(seed=0)
    assert quiet.render() is None
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray) and first.dtype == np.uint8 and first.shape[2] == 3
    for _ in range(30):
        env.step(env.action_space.sample())
    later = env.render()
    assert later.shape == first.shape and not np.array_equal(later, first)
    assert env.metadata["render_fps"] > 0
    frames = gym.make_vec(ENV_ID, num_envs=2, render_mode="rgb_array")
    frames.reset(seed=0)
    assert len(frames.render()) == 2
    with (
        pytest.warns(UserWarning, match="not in the possible render_modes"),  # Gymnasium's
        pytest.raises(TypeError, match="renders \\['rgb_array'\\]"),
    ):
        gym.make(ENV_ID, render_mode="ansi")
    with pytest.raises(TypeError, match="renders"):
        gym.make_vec(ENV_ID, num_envs=2, render_mode="ansi")
    with pytest.raises(TypeError, match="renders"):  # gym.make would wrap it (HumanRendering)
        HeatupEnv(render_mode="human")


def test_gym_make_vec_batches_by_default_and_equals_the_sync_vector_env() -> None:
    n = 3
    batched = gym.make_vec(ENV_ID, num_envs=n)  # no vectorization_mode: the batched entry
    assert isinstance(batched.unwrapped, HeatupVectorEnv)
    sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync")
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    obs_b, _ = batched.reset(seed=5)
    obs_s, _ = sync.reset(seed=5)
    actions = np.random.default_rng(0).uniform(-1, 1, (20, n, 5))
    for a in actions:
        for key in obs_b:
            assert obs_b[key].tobytes() == obs_s[key].tobytes(), key
        obs_b, r_b, term_b, trunc_b, _ = batched.step(a)
        obs_s, r_s, term_s, trunc_s, _ = sync.step(a)
        np.testing.assert_array_equal(r_b, r_s)
        np.testing.assert_array_equal(term_b, term_s)
        np.testing.assert_array_equal(trunc_b, trunc_s)


def test_sb3_make_vec_env_as_called_by_default_gives_the_same_episodes() -> None:
    venv = sb3_make_vec_env(ENV_ID, 2, seed=7)
    assert isinstance(venv, DummyVecEnv) and venv.get_attr("render_mode") == ["rgb_array"] * 2
    singles = [gym.make(ENV_ID) for _ in range(2)]
    expected = [env.reset(seed=7 + i)[0] for i, env in enumerate(singles)]
    obs = first = venv.reset()
    actions = np.random.default_rng(1).uniform(-1, 1, (10, 2, 5)).astype(np.float32)
    for a in actions:
        for i in range(2):
            for key in obs:
                assert obs[key][i].tobytes() == expected[i][key].tobytes(), key
        obs, rewards, _, _ = venv.step(a)
        steps = [env.step(a[i]) for i, env in enumerate(singles)]
        expected = [step[0] for step in steps]
        np.testing.assert_array_equal(rewards, np.float32([step[1] for step in steps]))
    # render_mode=None passed on purpose: the same env, and no warning at all
    quiet = make_vec_env(ENV_ID, n_envs=2, seed=7, env_kwargs={"render_mode": None})
    assert quiet.reset()["desired_goal"].tobytes() == first["desired_goal"].tobytes()


def test_sb3_contrib_tqc_with_her_trains_on_make_vec_env() -> None:
    venv = sb3_make_vec_env(ENV_ID, 2, seed=0)
    model = TQC(
        "MultiInputPolicy",
        venv,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=200,
        batch_size=64,
        buffer_size=2_000,
        policy_kwargs={"net_arch": [32, 32], "n_quantiles": 5},
        seed=0,
        device="cpu",
    )
    model.learn(600)
    assert model.num_timesteps == 600 and model.replay_buffer.size() == 300
    # HER relabelled through the VecEnv: every sampled reward is the env's compute_reward
    # of the (relabelled) desired goal
    batch = model.replay_buffer.sample(256, env=None)
    achieved = batch.next_observations["achieved_goal"].numpy()
    desired = batch.observations["desired_goal"].numpy()
    np.testing.assert_allclose(
        batch.rewards.numpy()[:, 0], compute_reward(achieved, desired), rtol=1e-6
    )
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 5) and venv.action_space.contains(action[0])
