"""The shield in the training loop: the transition carries the action that ran."""

from __future__ import annotations

import numpy as np

from npprl.agents.vec_env import SB3HeatupVecEnv
from npprl.control.shield_env import ShieldedVecEnv, ShieldWrapper
from npprl.envs.heatup import HeatupEnv

DRIVE = np.array([1.0, -1.0, 1.0, -1.0, -1.0], dtype=np.float32)  # at level and PT high


def test_gym_wrapper_reports_the_executed_action() -> None:
    env = ShieldWrapper(HeatupEnv())
    env.reset(seed=0, options={"initial_condition": "paper-90"})
    changed = 0
    for _ in range(30):
        _, _, terminated, _, info = env.step(DRIVE)
        assert not terminated and info["violation"] is None
        if info["shield_intervened"]:
            changed += 1
            assert not np.array_equal(info["executed_action"], DRIVE)
            assert info["shield"]["limit"]
        else:
            assert np.array_equal(info["executed_action"], DRIVE)
    assert changed >= 1


def test_vec_wrapper_reports_the_executed_action() -> None:
    venv = ShieldedVecEnv(SB3HeatupVecEnv(num_envs=2))
    venv.seed(0)
    venv.reset()
    for _ in range(20):
        venv.step_async(np.stack([DRIVE, np.zeros(5, dtype=np.float32)]))
        _, _, dones, infos = venv.step_wait()
        assert not dones.any()
        assert all("executed_action" in info for info in infos)
    assert venv.shield.stats()["interventions"] >= 1


def test_sac_stores_the_executed_action() -> None:
    from npprl.agents.shielded import ExecutedActionSAC

    class Logged(ShieldedVecEnv):
        ran: list[np.ndarray] = []  # noqa: RUF012

        def step_async(self, actions: np.ndarray) -> None:
            super().step_async(actions)
            assert self._executed is not None
            self.ran.append(self._executed.copy())

    venv = Logged(SB3HeatupVecEnv(num_envs=1))
    model = ExecutedActionSAC(
        "MultiInputPolicy", venv, learning_starts=100, buffer_size=100, seed=0
    )
    model.learn(total_timesteps=40)
    assert venv.shield.stats()["interventions"] >= 1
    stored = model.replay_buffer.actions[:40, 0]
    assert np.allclose(stored, np.concatenate(venv.ran), atol=1e-6)


def test_gym_wrapper_keeps_the_episodes_own_rate_limit() -> None:
    """A limit drawn for one episode (a reset option, as the wide task's) is kept, though
    the environment was built without one."""
    heat = np.array([0.0, 0.0, -0.2, -1.0, -0.6], dtype=np.float32)  # heater on, RHR Hx shut
    options = {
        "initial_condition": {"pressure_kgcm2": 26.0, "level_pct": 50.0, "temperature_c": 80.0},
        "target": {"pressure_kgcm2": 27.0, "level_pct": 50.0, "temperature_c": 120.0},
        "heatup_rate_limit_c_per_h": 28.0,
    }
    raw = HeatupEnv()
    raw.reset(seed=0, options=options)
    for _ in range(120):
        _, _, terminated, _, info = raw.step(heat)
        if terminated:
            break
    assert info["violation"] == "heatup_rate", "unshielded, this drive must break the limit"
    env = ShieldWrapper(HeatupEnv())
    env.reset(seed=0, options=options)
    limits = set()
    for _ in range(120):
        _, _, terminated, _, info = env.step(heat)
        assert not terminated and info["violation"] is None
        if info["shield_intervened"]:
            limits.add(info["shield"]["limit"])
    assert "heatup_rate" in limits
