"""The command filter: devices move ``gain`` of the way to the command, gain 1 changes
nothing, a jittery controller travels less, bad gains are refused naming the range."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from npprl import cli
from npprl.control.command import command_filter, filtered
from npprl.envs.core import HeatupCore
from npprl.envs.rollout import run_episodes

START: dict[str, Any] = {
    "initial_condition": {"pressure_kgcm2": 26.0, "level_pct": 50.0, "temperature_c": 100.0},
    "target": {"pressure_kgcm2": 27.0, "level_pct": 50.0, "temperature_c": 120.0},
}


def jittery(seed: int) -> Any:
    """Random commands around mid-stroke: what a controller reacting to noise does."""
    rng = np.random.default_rng(seed)

    def act(obs: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        n = len(obs["observation"])
        return rng.uniform(-0.4, 0.4, (n, 5)).astype(np.float32)

    return act


def test_a_device_moves_gain_of_the_way_to_its_command() -> None:
    positions = np.array([[0.2, 0.5, 1.0, 0.0, 0.5]])
    command = np.array([[1.0, -1.0, -1.0, 1.0, 0.0]], dtype=np.float32)  # setpoints 1,0,0,1,.5
    out = filtered(command, positions, 0.25)
    setpoints = (out + 1.0) / 2.0
    np.testing.assert_allclose(setpoints, [[0.4, 0.375, 0.75, 0.25, 0.5]], atol=1e-6)
    assert out.dtype == np.float32


def test_in_the_loop_gain_one_is_the_controller_and_less_gain_travels_less() -> None:
    seen: list[NDArray[np.float64]] = []

    def probe(actions: NDArray[np.float32], core: HeatupCore, active: Any) -> NDArray[np.float32]:
        seen.append(core.plant.devices.copy())
        out: NDArray[np.float32] = command_filter(0.5)(actions, core, active)
        return out

    plain = run_episodes(jittery(1), [3], [START], max_steps=30)
    same = run_episodes(jittery(1), [3], [START], max_steps=30, action_filter=command_filter(1))
    assert plain[0].device_travel == same[0].device_travel
    assert plain[0].episode_return == same[0].episode_return
    slow = run_episodes(jittery(1), [3], [START], max_steps=30, action_filter=probe)
    assert len(seen) == 30
    for device, travel in plain[0].device_travel.items():
        assert slow[0].device_travel[device] < travel, device


def test_bad_gains_are_refused_naming_the_range(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for bad in (0.0, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match=r"allowed range is \[0.01, 1.0\]"):
            command_filter(bad)
    args = ["evaluate", "--controller", "pi", "--suite", "cooldown-b", "--episodes", "1"]
    assert cli.main([*args, "--command-gain", "2"]) == 2
    assert "command gain = 2.0: allowed range is [0.01, 1.0]" in capsys.readouterr().err
    out = tmp_path / "r.json"
    assert cli.main([*args, "--command-gain", "0.5", "--shield", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["command_gain"] == 0.5 and "shield" in result
    assert "command gain 0.5" in capsys.readouterr().out
