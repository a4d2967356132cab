"""CAPS smoothness terms on the SAC actor (preset smooth_temporal, smooth_spatial)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from npprl.agents import FAST
from npprl.agents.smoothness import SmoothActorOptimizer, smoothness_loss
from npprl.agents.training import build_model
from npprl.agents.vec_env import SB3HeatupVecEnv

# without the terms (fast has them since npprl 0.6); each test adds the weights it needs
SMALL = FAST.replace(
    n_envs=2,
    learning_starts=800,
    buffer_size=3000,
    gradient_steps=1,
    smooth_temporal=0.0,
    smooth_spatial=0.0,
)


def _trained(preset, steps: int = 1000):  # type: ignore[no-untyped-def]
    env = SB3HeatupVecEnv(
        num_envs=preset.n_envs, observe_devices=True, observe_rate_limit=True, task="wide"
    )
    model = build_model(preset, env, 0, None)
    model.learn(steps)
    return model


def _batch(model):  # type: ignore[no-untyped-def]
    return model.replay_buffer.sample(64)


def test_the_terms_vanish_where_they_should_and_grow_with_their_weight() -> None:
    model = _trained(SMALL, 800)
    obs = _batch(model).observations
    with th.no_grad():
        same = smoothness_loss(model.actor, obs, obs, temporal=5.0, spatial=0.0)
        gen = th.Generator().manual_seed(0)
        one = smoothness_loss(model.actor, obs, obs, 0.0, 1.0, generator=gen)
        gen = th.Generator().manual_seed(0)
        ten = smoothness_loss(model.actor, obs, obs, 0.0, 10.0, generator=gen)
    assert float(same) == 0.0  # s' = s: no temporal change
    assert float(one) > 0.0 and float(ten) == pytest.approx(10.0 * float(one), rel=1e-6)
    with pytest.raises(
        ValueError, match=r"preset fast: smooth_temporal = -1.0: allowed range is \[0.0, 1000.0\]"
    ):
        FAST.replace(smooth_temporal=-1.0)


def test_sac_updates_carry_the_smoothness_gradient_and_nothing_else_changes() -> None:
    plain = _trained(SMALL)
    smooth = _trained(SMALL.replace(smooth_temporal=10.0, smooth_spatial=10.0))
    optimizer = smooth.actor.optimizer
    assert isinstance(optimizer, SmoothActorOptimizer) and optimizer.last_loss > 0.0
    assert not isinstance(plain.actor.optimizer, SmoothActorOptimizer)
    # the learning-rate schedule and the checkpointed state are the wrapped Adam's
    assert optimizer.param_groups is optimizer.inner.param_groups
    assert optimizer.state_dict()["state"].keys() == optimizer.inner.state_dict()["state"].keys()
    # the critics' first update saw the same data; the actors then differ
    a = th.cat([p.flatten() for p in plain.actor.parameters()])
    b = th.cat([p.flatten() for p in smooth.actor.parameters()])
    assert not th.allclose(a, b)


def test_the_smooth_actor_moves_less_between_consecutive_states() -> None:
    """The temporal term trained hard on a small budget: consecutive states' actions
    closer than without it, on the same data."""
    heavy = SMALL.replace(smooth_temporal=200.0, gradient_steps=4)
    plain, smooth = _trained(SMALL.replace(gradient_steps=4), 1200), _trained(heavy, 1200)
    batch = _batch(plain)
    with th.no_grad():
        gaps = [
            th.linalg.vector_norm(
                m.actor(batch.observations, deterministic=True)
                - m.actor(batch.next_observations, deterministic=True),
                dim=1,
            ).mean()
            for m in (plain, smooth)
        ]
    assert float(gaps[1]) < 0.5 * float(gaps[0]), gaps
    assert np.isfinite(float(gaps[1]))


def test_a_misread_moves_the_features_as_the_noisy_sensors_recompute_them() -> None:
    from npprl.agents.smoothness import misread
    from npprl.envs import mdp

    env = SB3HeatupVecEnv(num_envs=6, observe_devices=True, observe_rate_limit=True)
    env.seed(4)
    obs = env.reset()
    for _ in range(3):
        obs, *_ = env.step(np.zeros((6, 5), dtype=np.float32))
    tensors = {k: th.as_tensor(v, dtype=th.float64) for k, v in obs.items()}
    off = misread(tensors, th.Generator().manual_seed(1))
    true = mdp.denormalize_goal(obs["achieved_goal"])
    error = mdp.denormalize_goal(off["achieved_goal"].numpy()) - true
    assert np.all(np.abs(error) < 5 * 0.25 * mdp.TOLERANCE) and np.abs(error).min() > 0
    previous = true - obs["observation"][:, :3] * mdp.CHANGE_SCALE
    rate = obs["observation"][:, 3] * mdp.HEATUP_RATE_SCALE
    measured = true + error
    measured[:, 2] = true[:, 2]  # the PT bounds' dependence on T is left out of misread
    expected = mdp.features(measured, previous, rate)
    got = off["observation"].numpy()
    np.testing.assert_allclose(got[:, 4:8], expected[:, 4:8], atol=1e-5)
    np.testing.assert_allclose(got[:, :2], expected[:, :2], atol=1e-5)
    np.testing.assert_allclose(
        got[:, 2], obs["observation"][:, 2] + error[:, 2] / mdp.CHANGE_SCALE[2], atol=1e-5
    )
    np.testing.assert_array_equal(got[:, 3], obs["observation"][:, 3])  # heat-up rate
    np.testing.assert_array_equal(got[:, 8:], obs["observation"][:, 8:])  # devices, margin
    np.testing.assert_array_equal(off["desired_goal"].numpy(), obs["desired_goal"])
