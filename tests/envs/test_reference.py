"""The rate-aware temperature reference: the ramp a controller's temperature goal follows
under a heat-up-rate limit, how evaluations apply it, and how the tuning chooses it."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from scripts import tune_ramp

from npprl import cli
from npprl.agents.actor import ActorPolicy
from npprl.agents.pretrained import pretrained_dir
from npprl.envs.mdp import denormalize_goal, normalize_goal
from npprl.envs.reference import TemperatureRamp, check_ramp, ramped
from npprl.evaluation import controllers
from npprl.evaluation.run import evaluate


def test_the_ramp_starts_at_the_measurement_and_rises_at_its_fraction_of_the_limit() -> None:
    ramp = TemperatureRamp(0.5, 30.0)  # 15 °C/h: 0.25 °C per 60-s decision
    current, target = np.array([80.0, 150.0]), np.array([100.0, 170.0])
    first = ramp.step(current, target)
    assert np.allclose(first, current + 0.25)
    for _ in range(9):
        out = ramp.step(current + 5.0, target)  # the ramp does not follow the measurement
    assert np.allclose(out, current + 2.5)


def test_the_ramp_stops_at_the_target_and_drops_with_it() -> None:
    ramp = TemperatureRamp(1.0, 60.0)  # 1 °C per decision
    for _ in range(5):
        out = ramp.step(np.array([98.0]), np.array([100.0]))
    assert out.tolist() == [100.0]
    assert ramp.step(np.array([99.0]), np.array([90.0])).tolist() == [90.0]  # a cooldown
    assert ramp.step(np.array([90.0]), np.array([92.0])).tolist() == [91.0]  # from 90 again


def test_a_reset_or_a_new_batch_size_restarts_the_ramp_at_the_measurement() -> None:
    ramp = TemperatureRamp(1.0, 60.0)
    for _ in range(3):
        ramp.step(np.array([80.0, 80.0]), np.array([120.0, 120.0]))
    ramp.reset(np.array([True, False]))
    assert ramp.step(np.array([85.0, 85.0]), np.array([120.0, 120.0])).tolist() == [86.0, 84.0]
    assert ramp.step(np.array([70.0]), np.array([120.0])).tolist() == [71.0]


@pytest.mark.parametrize("bad", [0.0, 0.05, 1.5, math.nan, "fast", None])
def test_a_ramp_outside_its_range_is_refused_naming_the_value_and_the_range(bad: Any) -> None:
    with pytest.raises(ValueError, match=r"temperature ramp = .*\[0\.1, 1\.0\]"):
        check_ramp(bad)


def _recorder(seen: list[NDArray[np.float32]]) -> Any:
    def act(obs: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        seen.append(np.array(obs["desired_goal"]))
        return np.zeros((len(np.atleast_2d(obs["desired_goal"])), 5), dtype=np.float32)

    return act


def test_the_controller_sees_the_ramp_as_its_temperature_goal_and_nothing_else_changes() -> None:
    seen: list[NDArray[np.float32]] = []
    inner = _recorder(seen)
    assert ramped(inner, 0.8, None) is inner  # no limit: the controller itself
    act = ramped(inner, 0.5, 30.0)
    obs = {
        "observation": np.zeros((2, 14), dtype=np.float32),
        "achieved_goal": normalize_goal([[25.0, 50.0, 80.0], [26.0, 40.0, 150.0]]),
        "desired_goal": normalize_goal([[30.0, 45.0, 170.0], [27.0, 41.0, 120.0]]),
    }
    act(obs)
    goal = denormalize_goal(seen[0])
    assert np.allclose(goal[:, :2], [[30.0, 45.0], [27.0, 41.0]], atol=1e-4)
    assert np.allclose(goal[:, 2], [80.25, 120.0], atol=1e-4)  # heat-up ramps, cooldown not
    single = ramped(inner, 0.5, 30.0)
    single({k: v[0] for k, v in obs.items()})
    assert seen[-1].shape == (3,)


def test_an_agent_gets_its_ramp_only_under_a_limit_and_other_controllers_refuse_one() -> None:
    assert controllers.make("pretrained", 0, None, 0.85).temperature_ramp is None
    assert controllers.make("pretrained", 0, 28.0, 0.85).temperature_ramp == 0.85
    assert controllers.make("pretrained", 0, 28.0, 0.0).temperature_ramp is None
    assert controllers.make("pretrained", 0, 28.0).temperature_ramp == 0.85  # its card's
    assert controllers.make("pi", 0, 28.0).temperature_ramp == 0.8  # the PI's own
    assert controllers.make("pi", 0, 28.0, 0.9).temperature_ramp == 0.9
    with pytest.raises(ValueError, match=r"for an agent or the PI, not 'mpc'"):
        controllers.make("mpc", 0, 28.0, 0.85)
    with pytest.raises(ValueError, match=r"temperature ramp = 1\.2"):
        controllers.make("pretrained", 0, 28.0, 1.2)


def test_an_actor_card_with_a_bad_ramp_is_refused(tmp_path: Path) -> None:
    for name in ("actor.pt", "actor.json"):
        (tmp_path / name).write_bytes((pretrained_dir() / name).read_bytes())
    card = json.loads((tmp_path / "actor.json").read_text())
    (tmp_path / "actor.json").write_text(json.dumps({**card, "temperature_ramp": 3}))
    with pytest.raises(ValueError, match=r"not an npprl actor card .*temperature ramp = 3"):
        ActorPolicy.load(tmp_path)


def test_the_ramp_changes_a_rate_limited_evaluation_and_says_so_in_its_json() -> None:
    raw = evaluate("pretrained", "tech-spec", 2, 20_000_000, temperature_ramp=0.0)
    slow = evaluate("pretrained", "tech-spec", 2, 20_000_000, temperature_ramp=0.5)
    assert "temperature_ramp" not in raw and slow["temperature_ramp"] == 0.5
    t_raw = raw["metrics"]["median_time_to_reach_s"]["temperature"]
    t_slow = slow["metrics"]["median_time_to_reach_s"]["temperature"]
    assert t_raw is not None and (t_slow is None or t_slow > t_raw + 1800)  # 14 °C/h, not a burst
    free = evaluate("pretrained", "paper-heatup", 2, 20_000_000, temperature_ramp=0.5)
    plain = evaluate("pretrained", "paper-heatup", 2, 20_000_000, temperature_ramp=0.0)
    assert free["episodes"] == plain["episodes"]  # no limit: the same episodes, bit for bit


def test_evaluate_refuses_a_bad_ramp_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["--controller", "pretrained", "--suite", "tech-spec", "--episodes", "1"]
    code = cli.main(["evaluate", *args, "--temperature-ramp", "2"])
    err = capsys.readouterr().err
    assert code == 2 and "temperature ramp = 2.0" in err and "[0.1, 1.0]" in err
    assert "Traceback" not in err


def _row(ramp: float | None, success: float, time: float | None, travel: float) -> dict:  # type: ignore[type-arg]
    return {
        "temperature_ramp": ramp,
        "success": success,
        "violations": 1.0 - success,
        "median_time_to_all_min": time,
        "travel": travel,
    }


def test_the_tuning_chooses_the_widest_margin_to_both_bars() -> None:
    pi = _row(0.8, 1.0, 170.0, 6.0)  # travel bar 9.0
    rows = [
        _row(None, 1.0, 140.0, 12.0),  # no ramp: never chosen
        _row(0.8, 1.0, 169.0, 7.9),  # time margin 0.6%
        _row(0.85, 1.0, 162.0, 8.5),  # 4.7% and 5.6%: the widest
        _row(0.9, 1.0, 158.0, 9.1),  # over the travel bar
        _row(0.95, 0.98, 150.0, 7.0),  # less successful than the PI
    ]
    assert tune_ramp.choose(rows, pi) == rows[2]
    assert tune_ramp.choose(rows[3:], pi) is None


def test_the_tuning_command_runs_on_the_tuning_seeds_and_writes_its_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new" / "tune.json"
    tune_ramp.main(["--episodes", "2", "--fractions", "0.9", "--json", str(out)])
    text = capsys.readouterr().out
    assert "| pi | 0.8 |" in text and "| pretrained | 0.9 |" in text and "choice:" in text
    data = json.loads(out.read_text())
    assert [r["temperature_ramp"] for r in data["rows"]] == [None, 0.9]
    assert data["pi"]["episodes"] == 2


def test_an_explained_episode_under_a_limit_explains_the_goal_the_agent_was_given() -> None:
    """``explain_episode`` runs the agent as evaluation does: under tech-spec's limit the
    goal it saw (and whose attribution is shown) is its ramp, not the final target."""
    from npprl.agents.pretrained import load_pretrained
    from npprl.evaluation.explained import explain_episode

    policy = load_pretrained()
    done = explain_episode(policy, "tech-spec", 0, steps=4)
    seen = denormalize_goal(done.observations["desired_goal"][:3])
    measured = denormalize_goal(done.observations["achieved_goal"][0])
    step = policy.temperature_ramp * 28.0 / 60.0
    assert np.allclose(seen[:, 2], measured[2] + step * np.arange(1, 4), atol=1e-3)
    target = done.run.final_info["target"]["temperature_c"]
    assert target > seen[-1, 2] + 10.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--fractions", "0.8,2"], r"--fractions: '0.8,2': comma-separated ramps"),
        (["--fractions", "fast"], r"--fractions: 'fast'"),
        (["--command-gain", "0"], r"--command-gain: command gain = 0"),
        (["--episodes", "0"], r"--episodes 0: need at least 1"),
        (["--controller", "mpc"], r"--controller mpc: an agent"),
    ],
)
def test_the_tuning_command_refuses_bad_input_before_any_episode(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "tune.json"
    with pytest.raises(SystemExit):
        tune_ramp.main([*args, "--json", str(out)])
    assert re.search(message, capsys.readouterr().err)
    assert not out.exists()
