"""Explanations of the agent's decisions (npprl.explain): faithful to the network, to the
critic, to the plant, and without effect on what the agent does."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch as th

from npprl.agents import load_pretrained
from npprl.agents.actor import ActorPolicy, GoalActor
from npprl.control.shield import shield_for
from npprl.envs.core import HeatupConfig, HeatupCore
from npprl.explain import attribute, baseline, counterfactual, input_names
from npprl.explain import values as vs
from npprl.plant import DEVICES
from tests.tolerances import ACTION_ATOL


@pytest.fixture(scope="module")
def agent() -> ActorPolicy:
    return load_pretrained()


@pytest.fixture(scope="module")
def episode(agent: ActorPolicy) -> dict[str, np.ndarray]:
    """Forty decisions of the shipped agent on a heat-up, batched."""
    env = agent.make_env()
    obs, _ = env.reset(seed=3)
    seen = []
    for _ in range(40):
        seen.append(obs)
        obs, *_ = env.step(agent.predict(obs)[0])
    return {k: np.stack([o[k] for o in seen]) for k in obs}


def test_attributions_are_complete_and_converge(agent: ActorPolicy, episode: dict) -> None:
    coarse = attribute(agent, episode, steps=32)
    fine = attribute(agent, episode, steps=512)
    assert fine.values.shape == (40, len(DEVICES), len(input_names(agent.card)))
    # completeness: per device, attributions sum to action - baseline action
    gap = np.abs(fine.values.sum(axis=-1) - (fine.actions - fine.baseline_actions))
    np.testing.assert_allclose(gap, fine.completeness, atol=1e-9)
    assert fine.completeness.max() < 0.03
    assert np.median(fine.completeness) < 5e-3
    assert fine.completeness.max() < coarse.completeness.max() / 4  # error ~ 1/steps
    # the actions explained are the agent's
    np.testing.assert_allclose(fine.actions, agent.predict(episode)[0], rtol=0, atol=ACTION_ATOL)


def test_a_single_input_network_is_attributed_exactly() -> None:
    """A linear actor (no hidden layer, tiny weights: tanh ~ linear) is attributed by its
    weights times the input's distance from the baseline."""
    actor = GoalActor(13, [])
    with th.no_grad():
        actor.mu.weight.zero_()
        actor.mu.bias.zero_()
        actor.mu.weight[4, 3] = 1e-3  # spray <- heat-up-rate feature only
    policy = ActorPolicy(actor, {"observe_devices": True})
    obs = {k: v.copy() for k, v in baseline(policy.card).items()}
    obs["observation"][3] += 2.0
    why = attribute(policy, obs, steps=64)
    spray = why.values[0, DEVICES.index("spray")]
    assert why.inputs[int(np.argmax(np.abs(spray)))] == "heatup_rate"
    assert spray[3] == pytest.approx(np.tanh(2e-3), rel=1e-6)
    assert np.abs(np.delete(spray, 3)).max() == 0.0
    assert why.top(0, "spray", 1) == [("heatup_rate", pytest.approx(np.tanh(2e-3)))]


def test_explaining_does_not_change_the_agent(agent: ActorPolicy, episode: dict) -> None:
    before = agent.predict(episode)[0]
    state = {k: v.clone() for k, v in agent.actor.state_dict().items()}
    attribute(agent, episode, steps=16)
    assert agent.predict(episode)[0].tobytes() == before.tobytes()
    for k, v in agent.actor.state_dict().items():
        assert v.dtype == state[k].dtype and th.equal(v, state[k])


def test_wrong_observation_and_steps_are_refused(agent: ActorPolicy, episode: dict) -> None:
    short = {**episode, "observation": episode["observation"][:, :8]}
    with pytest.raises(ValueError, match="make_env"):
        attribute(agent, short)
    with pytest.raises(ValueError, match="steps = 1"):
        attribute(agent, episode, steps=1)


def test_value_heads_sum_to_the_total_and_survive_a_save(
    agent: ActorPolicy, tmp_path: Path
) -> None:
    split = vs.fit(agent, 0.98, episodes=4, epochs=3, hidden=(32,))
    held = vs.rollouts(agent, [vs.HELD_OUT_SEED + 7], 0.98)
    heads = split.predict(held.observation)
    assert heads.shape == (len(held.returns), len(vs.HEADS))
    total = vs.faithfulness(split, lambda o: split.predict(o).sum(axis=-1), held.observation)
    assert total["mean_abs_difference"] == pytest.approx(0.0, abs=1e-9)  # sum is the total
    assert total["pearson_r"] == pytest.approx(1.0)
    split.save(tmp_path)
    again = vs.ValueSplit.load(tmp_path)
    assert again.predict(held.observation).tobytes() == heads.tobytes()
    assert json.loads((tmp_path / "values.json").read_text())["heads"] == list(vs.HEADS)
    (tmp_path / "values.pt").write_bytes(b"not torch")
    with pytest.raises(ValueError, match="not npprl value heads"):
        vs.ValueSplit.load(tmp_path)
    meta = json.loads((tmp_path / "values.json").read_text())
    (tmp_path / "values.json").write_text(json.dumps({**meta, "hidden": [10**9, 10**9]}))
    with pytest.raises(ValueError, match=r"hidden width = 1000000000: allowed integers 1..4096"):
        vs.ValueSplit.load(tmp_path)  # refused before anything is allocated


def test_monte_carlo_returns_are_the_discounted_sums_of_each_term(agent: ActorPolicy) -> None:
    data = vs.rollouts(agent, [vs.FIT_SEED + 1], 0.5)
    # with gamma 0.5 a state's survival return is 0.1 * (1 + 0.5 + ...) <= 0.2
    assert data.returns[:, 0].max() <= 0.2 + 1e-12
    assert (data.returns[:, 1:4] >= 0).all() and (data.returns[:, 4] <= 0).all()
    assert (data.returns[:, 5] <= 0).all()  # device cost: never a gain


def test_counterfactual_agent_branch_is_the_live_future(agent: ActorPolicy) -> None:
    env = agent.make_env()
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        obs, *_ = env.step(agent.predict(obs)[0])
    core = env.unwrapped.core  # type: ignore[attr-defined]
    kept = core.plant.get_state()
    what_if = counterfactual(agent, core, device="spray", minutes=15)
    for name in ("rows", "history", "setpoints"):  # the live episode is untouched
        assert np.array_equal(getattr(core.plant.get_state(), name), getattr(kept, name))
    live = []
    for _ in range(15):
        obs, *_ = env.step(agent.predict(obs)[0])
        live.append(core.values()[0].copy())
    np.testing.assert_array_equal(what_if.values[0, 1:], np.array(live))  # the same bits
    held = what_if.setpoints[1, :, DEVICES.index("spray")]
    assert np.all(held == pytest.approx(what_if.held_at))
    summary = what_if.summary()
    assert summary["minutes"] == 15.0 and set(summary) >= {"agent", "held", "held_minus_agent"}
    with pytest.raises(ValueError, match="device = 'valve'"):
        counterfactual(agent, core, device="valve")
    with pytest.raises(ValueError, match=r"minutes = 0: allowed range is \[1, 360\]"):
        counterfactual(agent, core, minutes=0)


class Reckless:
    """Charging open, letdown shut, heaters full, no cooling, no spray: pt_high in minutes."""

    def predict(self, obs: dict[str, np.ndarray], deterministic: bool = True) -> tuple:
        wide = {"charging": 1.0, "letdown": -1.0, "heater": 1.0}
        row = [wide.get(d, -1.0) for d in DEVICES]
        return np.array([row] * obs["observation"].shape[0]), None


def test_a_shielded_counterfactual_runs_both_futures_through_the_shield() -> None:
    core = HeatupCore(1, HeatupConfig())
    core.reset_one(0, np.random.default_rng(3), None)
    bare = counterfactual(Reckless(), core, device="spray", minutes=60)
    assert bare.violation == ("pt_high", "pt_high") and not bare.summary()["shielded"]
    shield = shield_for(core.config.heatup_rate_limit_c_per_h)
    guarded = counterfactual(Reckless(), core, device="spray", minutes=60, shield=shield)
    assert guarded.violation == (None, None)
    summary = guarded.summary()
    assert summary["shielded"] and summary["minutes"] == 60.0
    assert all(summary[b]["shield_interventions"] > 0 for b in ("agent", "held"))
    assert shield.stats()["interventions"] == sum(guarded.interventions)


def test_branches_copy_everything_an_episode_carries() -> None:
    core = HeatupCore(3, HeatupConfig(observe_devices=True, reward="operator"))
    for i in range(3):
        core.reset_one(i, np.random.default_rng(i), {"heatup_rate_limit_c_per_h": 30.0 + i})
    core.step(np.full((3, 5), 0.2))
    copies = core.branches(2, 4)
    assert copies.n == 4
    for name in ("targets", "previous", "rate_limits", "last_move", "device_cost"):
        assert all(np.array_equal(row, getattr(core, name)[2]) for row in getattr(copies, name))
    np.testing.assert_array_equal(
        copies.observation()["observation"][1], core.observation()["observation"][2]
    )
    a = np.full((4, 5), -0.3)
    copies.step(a)
    core.step(np.concatenate([np.zeros((2, 5)), a[:1]]))
    np.testing.assert_array_equal(copies.values()[3], core.values()[2])  # same future, bit for bit
    with pytest.raises(ValueError, match="branches"):
        core.branches(3, 1)
