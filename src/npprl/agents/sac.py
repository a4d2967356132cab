"""SB3's SAC as npprl trains it: one switch more, for runs that start from a trained policy."""

from __future__ import annotations

import numpy as np
from stable_baselines3 import SAC
from stable_baselines3.common.noise import ActionNoise


class NpprlSAC(SAC):
    """SAC whose warm-up (the first ``learning_starts`` transitions, before any update) can
    act with the model's own stochastic policy instead of uniform random actions:
    ``policy_warm_up = True`` for a fine-tune (``npprl train --init-from``), which should
    fill its empty replay buffer with what it starts from, not with noise."""

    policy_warm_up: bool = False

    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        warm_up = 0 if self.policy_warm_up else learning_starts
        return super()._sample_action(warm_up, action_noise, n_envs)
