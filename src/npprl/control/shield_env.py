"""The shield in the training loop: a Gymnasium wrapper for ``npprl/Heatup-v0`` and a
Stable-Baselines3 ``VecEnvWrapper`` for ``SB3HeatupVecEnv``.

Both pass each action through a ``Shield`` before the plant sees it and put the action that
ran in ``info["executed_action"]`` (with ``info["shield_intervened"]`` and, when it
intervened, ``info["shield"]``: the limit, the predicted time to it, what changed). An
off-policy learner should store the executed action in its transition, not the one it
proposed: ``npprl.agents.shielded.ExecutedActionSAC`` does that for SB3's SAC.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from npprl.control.shield import Shield, shield_for
from npprl.envs.core import HeatupCore


def _core(env: Any) -> HeatupCore:
    core = getattr(env, "core", None)
    if not isinstance(core, HeatupCore):
        raise ValueError(
            f"{type(env).__name__} has no HeatupCore at .core: the shield needs the live "
            "plant of an npprl heat-up environment"
        )
    return core


class ShieldWrapper(
    gym.Wrapper[dict[str, NDArray[np.float32]], NDArray[np.float32], Any, NDArray[np.float32]]
):
    """``npprl/Heatup-v0`` with every action shielded, each episode's heat-up-rate limit
    (the environment's, or the one its reset options or task drew) kept too."""

    def __init__(self, env: gym.Env[Any, Any], shield: Shield | None = None) -> None:
        super().__init__(env)
        self.core = _core(env.unwrapped)
        self.shield = shield or shield_for(self.core.config.heatup_rate_limit_c_per_h)

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[dict[str, NDArray[np.float32]], SupportsFloat, bool, bool, dict[str, Any]]:
        executed, decision = self.shield.filter_actions(
            self.core.plant,
            np.asarray(action, dtype=np.float32).reshape(1, 5),
            rate_limits=self.core.rate_limits,
        )
        obs, reward, terminated, truncated, info = self.env.step(executed[0])
        info = dict(info)
        info["executed_action"] = executed[0]
        info["shield_intervened"] = bool(decision.intervened[0])
        if decision.interventions:
            info["shield"] = decision.interventions[0].as_dict()
        return obs, reward, terminated, truncated, info


class ShieldedVecEnv(VecEnvWrapper):
    """A ``SB3HeatupVecEnv`` with every action shielded, each plant under its episode's
    heat-up-rate limit (the wide task draws one for some episodes);
    ``infos[i]["executed_action"]``."""

    def __init__(self, venv: VecEnv, shield: Shield | None = None) -> None:
        super().__init__(venv)
        self.core = _core(venv)
        self.shield = shield or shield_for(self.core.config.heatup_rate_limit_c_per_h)
        self._executed: NDArray[np.float32] | None = None
        self._intervened: NDArray[np.bool_] | None = None
        self._records: dict[int, dict[str, Any]] = {}

    def reset(self) -> VecEnvObs:
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        executed, decision = self.shield.filter_actions(
            self.core.plant,
            np.asarray(actions, dtype=np.float32),
            rate_limits=self.core.rate_limits,
        )
        self._executed = executed
        self._intervened = decision.intervened
        self._records = {r.env: r.as_dict() for r in decision.interventions}
        self.venv.step_async(executed)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        assert self._executed is not None and self._intervened is not None
        for i, info in enumerate(infos):
            info["executed_action"] = self._executed[i].copy()
            info["shield_intervened"] = bool(self._intervened[i])
            if i in self._records:
                info["shield"] = self._records[i]
        return obs, rewards, dones, infos
