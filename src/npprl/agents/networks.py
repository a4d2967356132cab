"""What SB3 lacks for this task: a goal-deviation feature extractor, and the paper's
two-channel critic."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import MultiInputPolicy
from torch import nn

from npprl.agents.actor import EXTRA_FEATURES, goal_features
from npprl.envs.mdp import GOAL_HALF_RANGE, TOLERANCE


class GoalDeviationExtractor(BaseFeaturesExtractor):
    """observation ‖ achieved ‖ desired ‖ clip((desired − achieved) / tolerance, ±10) / 5.

    The last block is the deviation in units of each objective's tolerance band: 1 at its
    edge. It is computed inside the network from the goals, so HER relabelling changes it
    consistently (the environment's observation must not contain the goal)."""

    def __init__(self, observation_space: gym.spaces.Dict) -> None:
        obs_dim = int(np.prod(observation_space["observation"].shape or (0,)))
        super().__init__(observation_space, features_dim=obs_dim + EXTRA_FEATURES)
        self.scale: th.Tensor
        self.register_buffer("scale", th.as_tensor(GOAL_HALF_RANGE / TOLERANCE, dtype=th.float32))

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        return goal_features(
            observations["observation"],
            observations["achieved_goal"],
            observations["desired_goal"],
            self.scale,
        )


class TwoChannelQ(nn.Module):
    """Q(s, a): a state channel and an action channel (256 each, ReLU), concatenated, then
    a trunk (paper: 512-256-128-64), then one output."""

    def __init__(self, features_dim: int, action_dim: int, channel: int, trunk: list[int]) -> None:
        super().__init__()
        self.state = nn.Sequential(nn.Linear(features_dim, channel), nn.ReLU())
        self.action = nn.Sequential(nn.Linear(action_dim, channel), nn.ReLU())
        layers: list[nn.Module] = []
        width = 2 * channel
        for size in trunk:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        layers.append(nn.Linear(width, 1))
        self.trunk = nn.Sequential(*layers)

    def forward(self, features: th.Tensor, actions: th.Tensor) -> th.Tensor:
        out: th.Tensor = self.trunk(th.cat([self.state(features), self.action(actions)], dim=1))
        return out


class TwoChannelCritic(ContinuousCritic):
    """SB3's twin critic with ``TwoChannelQ`` networks in place of plain MLPs."""

    CHANNEL = 256

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        trunk = list(kwargs["net_arch"])
        super().__init__(*args, **{**kwargs, "net_arch": []})
        action_dim = int(np.prod(self.action_space.shape))  # type: ignore[arg-type]
        features_dim = kwargs["features_dim"]
        self.q_networks = []
        for idx in range(self.n_critics):
            q_net = TwoChannelQ(features_dim, action_dim, self.CHANNEL, trunk)
            self.add_module(f"qf{idx}", q_net)
            self.q_networks.append(q_net)

    def forward(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        return tuple(q_net(features, actions) for q_net in self.q_networks)

    def q1_forward(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        with th.no_grad():
            features = self.extract_features(obs, self.features_extractor)
        out: th.Tensor = self.q_networks[0](features, actions)
        return out


class TwoChannelSACPolicy(MultiInputPolicy):
    """SAC policy whose critics are ``TwoChannelCritic``."""

    def make_critic(
        self, features_extractor: BaseFeaturesExtractor | None = None
    ) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return TwoChannelCritic(**critic_kwargs).to(self.device)
