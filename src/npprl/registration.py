"""Registers npprl's environments with Gymnasium (done by ``import npprl``).

* ``npprl/Heatup-v1``: the environment on the current plant (backup heaters staged behind
  the heater demand, npprl 0.2).
* ``npprl/Heatup-v0``: the same environment on the npprl 0.1 plant (backup banks always on),
  kept so that 0.1's numbers can be reproduced; passing ``plant_params`` replaces that
  default as a whole.
"""

from __future__ import annotations

import gymnasium as gym

from npprl.protocol import EPISODE_STEPS

ENV_ID = "npprl/Heatup-v1"
LEGACY_ENV_ID = "npprl/Heatup-v0"
MAX_EPISODE_STEPS = EPISODE_STEPS


def register() -> None:
    for env_id, kwargs in (
        (ENV_ID, {}),
        (LEGACY_ENV_ID, {"plant_params": {"backup_heaters_staged": False}}),
    ):
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="npprl.envs.heatup:HeatupEnv",
            vector_entry_point="npprl.envs.vector:HeatupVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=kwargs,
        )
