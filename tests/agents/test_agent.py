"""The agent object: its card, checked once, and its ramp, kept per plant time."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from npprl.agent import AgentCard
from npprl.agents import load_pretrained
from npprl.envs import mdp
from npprl.plant import SNAPSHOTS

LIMIT = 28.0
COLD = {"initial_condition": "paper-50", "target": {"pressure_kgcm2": 30.0, "level_pct": 50.0,
        "temperature_c": 175.0}}  # fmt: skip


def _goal_c(agent, obs) -> float:  # type: ignore[no-untyped-def]
    return float(mdp.denormalize_goal(agent.inputs(obs)["desired_goal"])[0, 2])


def test_the_card_is_frozen_checked_once_and_round_trips() -> None:
    card = load_pretrained().card
    assert AgentCard.from_dict(card.to_dict()) == card
    with pytest.raises(dataclasses.FrozenInstanceError):
        card.temperature_ramp = None  # type: ignore[misc]
    for changes, message in [
        ({"temperature_ramp": 2.0}, r"temperature ramp = 2.0: must be in \[0.1, 1.0\]"),
        ({"command_gain": 0.0}, r"command_gain = 0.0"),
        ({"cooling_interlock": "yes"}, r"cooling_interlock = 'yes': must be true or false"),
        ({"observe_devices": False}, r"command_gain = 0.5 needs observe_devices = true"),
        ({"observe_devices": False, "command_gain": 1.0}, r"observation_dim = 14: .* takes 9"),
        ({"hidden": (128, 0)}, r"hidden width = 0: allowed integers 1..4096"),
    ]:
        with pytest.raises(ValueError, match=message):
            card.replace(**changes)
    assert card.replace(checkpoint="last").provenance["checkpoint"] == "last"


def test_the_ramp_rises_per_decision_and_looking_does_not_move_it() -> None:
    agent = load_pretrained()
    env = agent.make_env(heatup_rate_limit_c_per_h=LIMIT)
    obs, _ = env.reset(seed=0, options=COLD)
    measured = float(mdp.denormalize_goal(obs["achieved_goal"])[2])
    first = _goal_c(agent, obs)
    assert first == pytest.approx(measured + agent.card.temperature_ramp * LIMIT / 60.0, abs=1e-4)
    assert _goal_c(agent, obs) == first  # looked at twice: the same
    a, _ = agent.predict(obs)
    b, _ = agent.predict(obs)  # the same decision asked again: the same action
    np.testing.assert_array_equal(a, b)
    obs, *_ = env.step(a)
    step_c = agent.card.temperature_ramp * LIMIT / 60.0
    assert _goal_c(agent, obs) == pytest.approx(first + step_c, abs=1e-4)
    # a new episode starts the ramp again from the temperature measured then
    obs, _ = env.reset(seed=1, options={**COLD, "initial_condition": list(SNAPSHOTS)[2]})
    measured = float(mdp.denormalize_goal(obs["achieved_goal"])[2])
    assert _goal_c(agent, obs) == pytest.approx(measured + step_c, abs=1e-4)


def test_without_a_limit_or_unbound_the_goal_is_the_target() -> None:
    agent = load_pretrained()
    env = agent.make_env()
    obs, _ = env.reset(seed=0, options=COLD)
    np.testing.assert_array_equal(agent.inputs(obs)["desired_goal"][0], obs["desired_goal"])
    loose = load_pretrained()  # never bound: no plants, no limit to read
    limited = agent.make_env(heatup_rate_limit_c_per_h=LIMIT)
    obs, _ = limited.reset(seed=0, options=COLD)
    np.testing.assert_array_equal(loose.inputs(obs)["desired_goal"][0], obs["desired_goal"])
    assert not np.array_equal(agent.inputs(obs)["desired_goal"][0], obs["desired_goal"])


def test_a_batch_of_other_plants_under_a_limit_is_refused() -> None:
    agent = load_pretrained()
    env = agent.make_env(heatup_rate_limit_c_per_h=LIMIT)
    obs, _ = env.reset(seed=0, options=COLD)
    batch = {k: np.stack([v, v, v]) for k, v in obs.items()}
    with pytest.raises(ValueError, match="3 observations for an agent bound to 1 plants"):
        agent.predict(batch)


def test_replace_gives_a_new_agent_and_leaves_this_one() -> None:
    agent = load_pretrained()
    plain = agent.replace(temperature_ramp=None, cooling_interlock=False)
    assert agent.card.temperature_ramp == 0.85 and agent.cooling_interlock
    assert plain.card.temperature_ramp is None and not plain.actor.cooling_interlock
    assert agent.actor.cooling_interlock  # the PyTorch twin follows each card
    with pytest.raises(ValueError, match="the architecture is the network's own"):
        agent.replace(hidden=(64, 64))
