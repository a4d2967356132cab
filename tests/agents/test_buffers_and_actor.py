from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from npprl.agents import FAST, ActorPolicy
from npprl.agents.buffers import PAPER_HER_OFFSET, PaperHerReplayBuffer
from npprl.agents.checkpoints import load_buffer, save_buffer
from npprl.agents.training import build_model
from npprl.agents.vec_env import SB3HeatupVecEnv
from tests.tolerances import ACTION_ATOL


def test_paper_her_relabels_5_percent_with_the_goal_3_steps_ahead() -> None:
    env = SB3HeatupVecEnv(num_envs=1, max_episode_steps=20)
    buffer = PaperHerReplayBuffer(
        200, env.observation_space, env.action_space, env=env, n_sampled_goal=1
    )
    obs = env.reset()
    rng = np.random.default_rng(0)
    achieved = []
    for _ in range(20):
        action = rng.uniform(-1, 1, (1, 5)).astype(np.float32)
        next_obs, reward, done, infos = env.step(action)
        real_next = infos[0].get("terminal_observation", {k: v[0] for k, v in next_obs.items()})
        buffer.add(obs, {k: v[None] for k, v in real_next.items()}, action, reward, done, infos)
        achieved.append(real_next["achieved_goal"])
        obs = next_obs
        if done[0]:
            break
    n = len(achieved)
    assert n > 5
    indices = np.arange(n)
    goals = buffer._sample_goals(indices, np.zeros(n, dtype=np.int64))
    expected = np.array([achieved[min(i + PAPER_HER_OFFSET, n - 1)] for i in range(n)])
    np.testing.assert_array_equal(goals, expected)
    assert buffer.her_ratio == 0.05
    batch = buffer.sample(4000)
    desired = batch.observations["desired_goal"].numpy()
    relabelled = ~np.isclose(desired, desired[0]).all(axis=1)
    assert 0.03 < relabelled.mean() < 0.07


def _model() -> object:
    env = SB3HeatupVecEnv(num_envs=2, observe_devices=True)
    return build_model(FAST.replace(n_envs=2, learning_starts=800, buffer_size=2000), env, 0, None)


def test_exported_actor_acts_as_the_sb3_policy(tmp_path: Path) -> None:
    model = _model()
    actor = ActorPolicy.from_sb3(model, {"observe_devices": True, "seed": 0})
    env = SB3HeatupVecEnv(num_envs=3, observe_devices=True)
    obs = env.reset()
    sb3_action, _ = model.predict(obs, deterministic=True)  # type: ignore[attr-defined]
    ours, _ = actor.predict(obs)
    np.testing.assert_allclose(ours, sb3_action, rtol=0, atol=ACTION_ATOL)
    single, _ = actor.predict({k: v[0] for k, v in obs.items()})
    assert single.shape == (5,)
    np.testing.assert_array_equal(single, ours[0])  # each row acts alone
    actor.save(tmp_path / "actor")
    loaded = ActorPolicy.load(tmp_path / "actor")
    assert loaded.predict(obs)[0].tobytes() == ours.tobytes()  # identical after save/load
    stochastic, _ = loaded.predict(obs, deterministic=False)
    assert np.all(np.abs(stochastic) <= 1.0) and not np.allclose(stochastic, ours)


def test_actor_refuses_the_wrong_observation() -> None:
    model = _model()
    actor = ActorPolicy.from_sb3(model, {"observe_devices": True})
    obs = SB3HeatupVecEnv(num_envs=1, observe_devices=False).reset()
    with pytest.raises(ValueError, match="observe_devices=True"):
        actor.predict(obs)


def test_an_actor_that_observes_the_rate_limit_makes_its_environment_and_says_so() -> None:
    env = SB3HeatupVecEnv(num_envs=2, observe_devices=True, observe_rate_limit=True)
    model = build_model(FAST.replace(n_envs=2, learning_starts=800, buffer_size=2000), env, 0, None)
    actor = ActorPolicy.from_sb3(model, {"observe_devices": True, "observe_rate_limit": True})
    own = actor.make_env(heatup_rate_limit_c_per_h=28.0)
    obs, _ = own.reset(seed=0)
    assert obs["observation"].shape == (14,) and obs["observation"][-1] == np.float32(2.8)
    assert actor.predict(obs)[0].shape == (5,)
    without = SB3HeatupVecEnv(num_envs=1, observe_devices=True).reset()
    with pytest.raises(ValueError, match="observe_devices=True, observe_rate_limit=True"):
        actor.predict(without)
    older = ActorPolicy.from_sb3(_model(), {"observe_devices": True})  # a 0.3 card: no key
    assert not older.observe_rate_limit
    assert older.make_env().reset(seed=0)[0]["observation"].shape == (13,)


def test_saved_buffer_keeps_what_relabelling_reads(tmp_path: Path) -> None:
    """The operator reward's device cost (and the heat-up-rate violation) live in the infos
    HER passes to compute_reward: a resumed run must relabel with them too."""
    preset = FAST.replace(n_envs=2, learning_starts=800, buffer_size=2000, reward="operator")
    env = SB3HeatupVecEnv(num_envs=2, observe_devices=True, reward="operator")
    model = build_model(preset, env, 0, None)
    model.learn(total_timesteps=720)  # collect only: one whole episode per env
    buffer = model.replay_buffer
    save_buffer(buffer, tmp_path / "buffer.npz")
    fresh = build_model(preset, SB3HeatupVecEnv(num_envs=2, observe_devices=True), 1, None)
    with pytest.warns(UserWarning, match="truncated"):  # the episodes still running are cut
        load_buffer(fresh.replay_buffer, tmp_path / "buffer.npz")
    n = buffer.pos
    costs = [[i.get("device_cost", 0.0) for i in row] for row in buffer.infos[:n]]
    again = [[i.get("device_cost", 0.0) for i in row] for row in fresh.replay_buffer.infos[:n]]
    assert np.asarray(costs).max() > 0 and costs == again
    batch = fresh.replay_buffer.sample(64)  # relabelled rewards carry the cost
    assert float(batch.rewards.max()) < 30.1
