"""The heater-spray interlock while cooling (``GoalActor.interlock``): its arithmetic, the
card that carries it, its ONNX graph, its explanation, and the evaluation that applies it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch as th

from npprl import cli
from npprl.agents import load_pretrained
from npprl.agents.actor import COOLING_BAND_C, ActorPolicy, GoalActor
from npprl.agents.onnx_export import export
from npprl.deploy import load_onnx
from npprl.envs import scenarios
from npprl.envs.mdp import GOAL_HALF_RANGE, HEATER, SPRAY, setpoints_from_actions
from npprl.evaluation import controllers
from npprl.evaluation.run import evaluate
from npprl.explain import attribute
from tests.tolerances import ACTION_ATOL

OTHERS = [0, 1, 3]  # charging, letdown, RHR Hx: never touched


def _goals(gap_c: np.ndarray) -> tuple[th.Tensor, th.Tensor]:
    """Achieved and desired goals (n, 3) whose temperature goal is ``gap_c`` [°C] from it."""
    achieved = th.zeros((len(gap_c), 3), dtype=th.float32)
    desired = achieved.clone()
    desired[:, 2] = th.as_tensor(gap_c / GOAL_HALF_RANGE[2], dtype=th.float32)
    return achieved, desired


def test_cooling_lowers_heater_and_spray_by_their_overlap_and_nothing_else() -> None:
    actor = GoalActor(13, [8], cooling_interlock=True)
    rng = np.random.default_rng(0)
    asked = th.as_tensor(rng.uniform(-1, 1, (400, 5)), dtype=th.float32)
    gap = np.where(np.arange(400) % 2 == 0, -3.5, -2.5)  # cooling beyond the band, and within
    out = actor.interlock(asked, *_goals(gap)).numpy()
    before, after = setpoints_from_actions(asked.numpy()), setpoints_from_actions(out)
    cooling = gap < -COOLING_BAND_C
    overlap = np.minimum(before[:, HEATER], before[:, SPRAY])
    np.testing.assert_allclose(after[:, HEATER], before[:, HEATER] - overlap * cooling, atol=1e-6)
    np.testing.assert_allclose(after[:, SPRAY], before[:, SPRAY] - overlap * cooling, atol=1e-6)
    np.testing.assert_array_equal(out[:, OTHERS], asked.numpy()[:, OTHERS])
    np.testing.assert_array_equal(out[~cooling], asked.numpy()[~cooling])
    # cooling: one of the two is closed, and heater less spray is what was asked
    assert np.min(after[cooling][:, [HEATER, SPRAY]], axis=1).max() < 1e-6
    np.testing.assert_allclose(
        (after - before)[:, HEATER] - (after - before)[:, SPRAY], 0.0, atol=1e-6
    )
    off = GoalActor(13, [8])
    assert th.equal(off.interlock(asked, *_goals(gap)), asked)


def test_the_shipped_agent_carries_it_in_torch_and_onnx_alike(tmp_path: Path) -> None:
    agent = load_pretrained()
    assert agent.card.cooling_interlock is True and agent.cooling_interlock
    assert agent.actor.cooling_interlock
    runtime = load_onnx(export(agent, tmp_path / "actor.onnx"))
    assert runtime.cooling_interlock
    rng = np.random.default_rng(1)
    n = 2000
    obs = {
        "observation": rng.uniform(0, 1, (n, 14)).astype(np.float32),
        "achieved_goal": rng.uniform(-1, 1, (n, 3)).astype(np.float32),
        "desired_goal": rng.uniform(-1, 1, (n, 3)).astype(np.float32),
    }
    ours = agent.predict(obs)[0]
    np.testing.assert_allclose(runtime.predict(obs)[0], ours, rtol=0, atol=ACTION_ATOL)
    plain = agent.replace(cooling_interlock=False).predict(obs)[0]  # a new agent: this one stays
    np.testing.assert_array_equal(agent.predict(obs)[0], ours)
    changed = np.abs(plain - ours).max(axis=1) > 0
    assert 0.2 < changed.mean() < 0.8  # the cooling states, where heater and spray overlap
    np.testing.assert_array_equal(plain[:, OTHERS], ours[:, OTHERS])


@pytest.mark.parametrize("bad", ["yes", 1, None])
def test_an_actor_card_with_a_bad_interlock_is_refused_by_name(tmp_path: Path, bad: object) -> None:
    agent = load_pretrained()
    agent.save(tmp_path)
    card = json.loads((tmp_path / "actor.json").read_text())
    (tmp_path / "actor.json").write_text(json.dumps({**card, "cooling_interlock": bad}))
    with pytest.raises(ValueError, match=r"cooling_interlock = .*must be true or false"):
        ActorPolicy.load(tmp_path)


def test_evaluation_applies_it_says_so_and_can_turn_it_off() -> None:
    on = evaluate("pretrained", "cooldown-a", 1, 20_000_000)
    off = evaluate("pretrained", "cooldown-a", 1, 20_000_000, cooling_interlock=False)
    assert on["cooling_interlock"] is True and "cooling_interlock" not in off
    assert on["episodes"][0]["device_travel"] != off["episodes"][0]["device_travel"]
    # a heat-up never cools: the same episode, bit for bit
    heat_on = evaluate("pretrained", "paper-heatup", 1, 20_000_000)
    heat_off = evaluate("pretrained", "paper-heatup", 1, 20_000_000, cooling_interlock=False)
    assert heat_on["episodes"] == heat_off["episodes"]
    for other in ("pi", "mpc", "random", "hold"):
        message = f"cooling interlock = True: for an agent, not '{other}'"
        with pytest.raises(ValueError, match=message):
            controllers.make(other, cooling_interlock=True)


def test_evaluate_refuses_it_for_the_pi_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(
        ["evaluate", "--controller", "pi", "--suite", "cooldown-b", "--episodes", "1",
         "--cooling-interlock"]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "for an agent, not 'pi'" in err and "Traceback" not in err


def test_its_share_of_each_action_is_an_input_and_the_attribution_stays_complete() -> None:
    agent = load_pretrained()
    env = agent.make_env()
    options = scenarios.get("cooldown-a").options(np.random.default_rng(0))
    obs, _ = env.reset(seed=0, options=options)
    seen = []
    for _ in range(12):
        seen.append(obs)
        obs, *_ = env.step(agent.predict(obs)[0])
    batch = {k: np.stack([o[k] for o in seen]) for k in obs}
    why = attribute(agent, batch, steps=64)
    j = why.inputs.index("cooling_interlock")
    np.testing.assert_allclose(why.actions, agent.predict(batch)[0], rtol=0, atol=ACTION_ATOL)
    assert why.completeness.max() < 0.05
    assert np.abs(why.values[:, [HEATER, SPRAY], j]).max() > 0.05  # it acts on this cooldown
    np.testing.assert_array_equal(why.values[:, OTHERS, j], 0.0)
    assert "interlock" in why.grouped()
