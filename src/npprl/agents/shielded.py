"""SAC trained with the safety shield in the loop: the replay buffer stores the action that
ran (``info["executed_action"]`` of ``npprl.control.shield_env``), not the one proposed."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer

from npprl.agents.sac import NpprlSAC


class ExecutedActionSAC(NpprlSAC):
    """npprl's SAC, storing the executed action where the environment reports one."""

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        executed = np.array(
            [
                info.get("executed_action", proposed)
                for info, proposed in zip(infos, buffer_action, strict=True)
            ],
            dtype=buffer_action.dtype,
        )
        # the action space is [-1, 1]: scaled and unscaled actions coincide
        super()._store_transition(replay_buffer, executed, new_obs, reward, dones, infos)
