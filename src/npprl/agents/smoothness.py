"""Action smoothness for the SAC actor: CAPS (Mysore et al., 2021), preset fields
``smooth_temporal`` and ``smooth_spatial``.

Each actor update adds to SAC's actor loss

    smooth_temporal x mean ||mu(s) - mu(s')||_2  +  smooth_spatial x mean ||mu(s) - mu(s~)||_2

over the batch SAC sampled for that update: mu is the deterministic action tanh(mean) in
[-1, 1], s' the transition's next observation (the same goal), and s~ the observation as it
would be with P, V and T read off by Gaussian errors of SENSOR_SIGMA (a quarter of each
objective's tolerance band), the features derived from them moved to match (``misread``): a
sensor that reads a little off should not move the devices. (The first version, npprl
9a68759, moved only the achieved goal, by the same errors.) The terms live in the actor's
loss, not in the reward, so the critic never learns that ending an episode is cheaper than
moving (a heavy device cost in the reward teaches exactly that: docs/results.md). Units: the
actor loss is -Q, so a weight w charges about w x 2 reward units per stroke of a one-step
change (an action unit is half a stroke).

SB3's SAC has no hook for an extra actor loss; ``install`` wraps the actor's optimizer so
that, after SAC's ``actor_loss.backward()``, its ``step`` first adds the gradient of these
terms, computed on the batch the replay buffer last returned (``last_sample``, kept by
npprl's buffers). Everything else of the update is SB3's.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer

from npprl.envs.mdp import CHANGE_SCALE, GOAL_HALF_RANGE, MARGIN_SCALE, TOLERANCE

SENSOR_SIGMA = (0.25 * TOLERANCE).tolist()
"""The spatial term's reading error, 1 sigma: a quarter of the P, V and T tolerance bands
(0.25 kg/cm², 0.5 %, 0.75 °C)."""


def misread(
    observations: dict[str, th.Tensor], generator: th.Generator | None = None
) -> dict[str, th.Tensor]:
    """``observations`` as the agent would see them if P, V and T were read off by Gaussian
    errors of SENSOR_SIGMA: the achieved goal, the 60-s changes (from a true previous
    reading) and the PT and level margins all move with the error (the PT bounds' own
    dependence on T left out); the heat-up rate, the devices and the target do not."""
    achieved = observations["achieved_goal"]
    dtype = achieved.dtype
    error = th.randn(achieved.shape, generator=generator, dtype=dtype) * th.as_tensor(
        SENSOR_SIGMA, dtype=dtype
    )
    features = observations["observation"].clone()
    features[:, 0:3] += error / th.as_tensor(CHANGE_SCALE, dtype=dtype)
    features[:, 4] += error[:, 0] / MARGIN_SCALE  # P above the PT curve's lower bound
    features[:, 5] -= error[:, 0] / MARGIN_SCALE  # P below its upper bound
    features[:, 6] += error[:, 1] / MARGIN_SCALE  # level above its low limit
    features[:, 7] -= error[:, 1] / MARGIN_SCALE  # and below its high limit
    return {
        **observations,
        "observation": features,
        "achieved_goal": achieved + error / th.as_tensor(GOAL_HALF_RANGE, dtype=dtype),
    }


class RememberingDictReplayBuffer(DictReplayBuffer):
    """SB3's Dict buffer (no HER) that keeps the batch it last returned (``last_sample``)."""

    last_sample: Any = None

    def sample(self, batch_size: int, env: Any = None) -> Any:
        self.last_sample = super().sample(batch_size, env)
        return self.last_sample


def smoothness_loss(
    actor: Any,
    observations: dict[str, th.Tensor],
    next_observations: dict[str, th.Tensor],
    temporal: float,
    spatial: float,
    generator: th.Generator | None = None,
) -> th.Tensor:
    """The CAPS terms (module docstring) for an SB3 SAC actor on one batch."""
    mu = actor(observations, deterministic=True)
    loss = th.zeros((), dtype=mu.dtype)
    if temporal > 0.0:
        mu_next = actor(next_observations, deterministic=True)
        loss = loss + temporal * th.linalg.vector_norm(mu - mu_next, dim=1).mean()
    if spatial > 0.0:
        mu_noisy = actor(misread(observations, generator), deterministic=True)
        loss = loss + spatial * th.linalg.vector_norm(mu - mu_noisy, dim=1).mean()
    return loss


class SmoothActorOptimizer:
    """The actor's optimizer, adding the smoothness gradient before each step; learning
    rate, state dict and zero_grad are the wrapped optimizer's."""

    def __init__(self, inner: th.optim.Optimizer, model: Any, temporal: float, spatial: float):
        self.inner = inner
        self.model = model
        self.temporal = temporal
        self.spatial = spatial
        self.last_loss = 0.0

    @property
    def param_groups(self) -> list[dict[str, Any]]:
        return self.inner.param_groups

    def zero_grad(self, set_to_none: bool = True) -> None:
        self.inner.zero_grad(set_to_none=set_to_none)

    def state_dict(self) -> dict[str, Any]:
        return self.inner.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.inner.load_state_dict(state)

    def step(self, closure: Any = None) -> Any:
        batch = getattr(self.model.replay_buffer, "last_sample", None)
        if batch is None:
            raise RuntimeError("smoothness: the replay buffer keeps no last_sample")
        loss = smoothness_loss(
            self.model.actor,
            batch.observations,
            batch.next_observations,
            self.temporal,
            self.spatial,
        )
        loss.backward()  # type: ignore[no-untyped-call]
        self.last_loss = float(loss.detach())
        return self.inner.step(closure)


def install(model: Any, temporal: float, spatial: float) -> None:
    """Make ``model`` (an SB3 SAC whose replay buffer keeps ``last_sample``) add the
    smoothness terms to every actor update; nothing at 0 and 0."""
    if temporal <= 0.0 and spatial <= 0.0:
        return
    if not hasattr(model.replay_buffer, "last_sample"):
        raise TypeError(f"{type(model.replay_buffer).__name__} keeps no last_sample")
    optimizer = model.actor.optimizer
    if isinstance(optimizer, SmoothActorOptimizer):
        optimizer = optimizer.inner
    model.actor.optimizer = SmoothActorOptimizer(optimizer, model, temporal, spatial)


__all__ = (
    "SENSOR_SIGMA",
    "RememberingDictReplayBuffer",
    "SmoothActorOptimizer",
    "install",
    "misread",
    "smoothness_loss",
)
