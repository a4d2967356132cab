"""NpprlSAC's warm-up switch: a fine-tune fills its buffer with its own policy's actions."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from npprl.agents import presets
from npprl.agents.training import build_model
from npprl.agents.vec_env import SB3HeatupVecEnv


@pytest.mark.parametrize("policy_warm_up", [False, True])
def test_the_warm_up_acts_randomly_unless_told_to_use_the_policy(policy_warm_up: bool) -> None:
    preset = presets.get("fast").replace(n_envs=2, her="off", learning_starts=1000)
    env = SB3HeatupVecEnv(num_envs=2, observe_devices=True, observe_rate_limit=True, task="wide")
    model = build_model(preset, env, seed=0, tensorboard=None)
    model._last_obs = env.reset()  # type: ignore[assignment]
    model.policy_warm_up = policy_warm_up
    asked = np.full((2, 5), 0.25, dtype=np.float32)

    def predict(
        obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False
    ) -> Any:
        return asked, None

    model.predict = predict  # type: ignore[method-assign]
    action, _ = model._sample_action(preset.learning_starts, None, n_envs=2)
    assert model.num_timesteps < preset.learning_starts
    assert np.array_equal(action, asked) is policy_warm_up
