"""Training with the shield in the loop (preset field ``shield``): the learner is SB3's SAC
that stores the executed action, every training plant is shielded under its episode's own
heat-up-rate limit, and validation runs the agent alone."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from npprl.agents.presets import FAST
from npprl.agents.shielded import ExecutedActionSAC
from npprl.agents.training import prepare, train
from npprl.control.shield import Shield
from npprl.control.shield_env import ShieldedVecEnv

TINY = FAST.replace(
    n_envs=4,
    total_timesteps=1600,
    learning_starts=1500,
    gradient_steps=1,
    buffer_size=4000,
    eval_every_steps=800,
    eval_episodes=2,
)


def test_a_shielded_preset_trains_through_the_shield(tmp_path: Path) -> None:
    session = prepare(TINY.replace(shield=True), 0, tmp_path / "run", False, ["test"])
    model = session.model
    assert isinstance(model, ExecutedActionSAC)
    venv = model.get_env()
    assert isinstance(venv, ShieldedVecEnv)
    ran: list[np.ndarray] = []
    limits_seen: list[object] = []
    step_async, filter_actions = venv.step_async, venv.shield.filter_actions

    def logged(actions: np.ndarray) -> None:
        step_async(actions)
        assert venv._executed is not None
        ran.append(venv._executed.copy())

    def seen(plant: Any, action: Any, active: Any = None, rate_limits: Any = None) -> Any:
        limits_seen.append(rate_limits)
        return filter_actions(plant, action, active, rate_limits)

    venv.step_async = logged  # type: ignore[method-assign]
    venv.shield.filter_actions = seen  # type: ignore[method-assign]
    model.learn(total_timesteps=400)
    assert venv.shield.decisions == 400
    # each plant is checked under its episode's own limit (the wide task draws them)
    assert limits_seen and all(x is venv.core.rate_limits for x in limits_seen)
    buffer = model.replay_buffer
    assert buffer is not None
    stored = np.concatenate([buffer.actions[k] for k in range(len(ran))])  # type: ignore[attr-defined]
    assert np.allclose(stored, np.concatenate(ran), atol=1e-6)
    assert venv.shield.stats()["interventions"] >= 1, "random actions must meet the shield"


def test_a_shielded_run_validates_and_tests_the_agent_alone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    checked: list[int] = []
    decide = Shield.decide

    def counted(self: Shield, plant: Any, *args: Any, **kwargs: Any) -> Any:
        checked.append(plant.n)
        return decide(self, plant, *args, **kwargs)

    monkeypatch.setattr(Shield, "decide", counted)
    out = tmp_path / "run"
    result = train(TINY.replace(shield=True), 0, out, show_progress=False, test_episodes=2)
    assert "shield = true" in (out / "config.toml").read_text()
    assert (out / "actor" / "actor.json").exists() and result["test"]["episodes"] == 2
    # the training transitions went through the shield; validation and the test did not
    assert sum(checked) == TINY.total_timesteps
