"""The robustness suite's sensor noise reaches the controller (and only the controller)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from npprl.envs import mdp
from npprl.evaluation import controllers, run, suites


def _spy_run(monkeypatch: pytest.MonkeyPatch, suite: str) -> tuple[np.ndarray, np.ndarray]:
    """(what the plant had, what the controller saw): raw (P, V, T) per decision."""
    seen: list[np.ndarray] = []
    truth: list[np.ndarray] = []

    def spy(obs: dict[str, Any]) -> np.ndarray:
        seen.append(mdp.denormalize_goal(obs["achieved_goal"]))
        return np.zeros((len(obs["achieved_goal"]), 5), dtype=np.float32)

    monkeypatch.setattr(
        controllers,
        "make",
        lambda spec, seed=0, limit=None, ramp=None, interlock=None: controllers.ControllerSpec(
            "spy", spy, False
        ),
    )
    real = run.run_episodes

    def recording(act: Any, *args: Any, **kwargs: Any) -> Any:
        def outer(obs: dict[str, Any]) -> Any:
            truth.append(mdp.denormalize_goal(obs["achieved_goal"]))
            return act(obs)

        return real(outer, *args, **kwargs)

    monkeypatch.setattr(run, "run_episodes", recording)
    result = run.evaluate("spy", suite, 3, seed=11)
    assert result["suite"] == suite
    return np.concatenate(truth), np.concatenate(seen)


def test_robustness_controllers_see_noise_of_the_stated_sigma(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    truth, seen = _spy_run(monkeypatch, "robustness")
    error = seen - truth
    assert error.shape[0] > 50
    assert np.all(np.abs(error.mean(axis=0)) < 0.3 * suites.SENSOR_SIGMA)
    assert np.allclose(error.std(axis=0), suites.SENSOR_SIGMA, rtol=0.3)


def test_other_suites_show_the_truth(monkeypatch: pytest.MonkeyPatch) -> None:
    truth, seen = _spy_run(monkeypatch, "paper-heatup")
    assert np.array_equal(truth, seen)


def test_the_json_says_what_noise_and_limit_applied() -> None:
    noisy = run.evaluate("hold", "robustness", 1, seed=3)
    assert noisy["sensor_sigma"] == suites.SENSOR_SIGMA.tolist()
    assert noisy["heatup_rate_limit_c_per_h"] is None
    spec = run.evaluate("hold", "tech-spec", 1, seed=3)
    assert spec["sensor_sigma"] is None and spec["heatup_rate_limit_c_per_h"] == 28.0
