"""Why the agent set each device as it did: integrated gradients (Captum) per decision.

The actor sees the observation features, the current (P, V, T) and the target; its network
works on the deviation target − current. The attribution is over the inputs an operator
names: the plant's motion and margins (``observation``), the current P, V and T, and their
deviations from the target (the target enters only through them), so that every input is
one physical quantity and they can be moved independently.

Baseline (the "nothing to do" state the attributions are measured from): the plant steady
on its target at the centre of the paper's target ranges (27.5 kg/cm², 40 %, 145 °C), with
no change over the last minute, no heat-up, the PT and level margins of that state, the
devices at their reset positions (heater and RHR Hx 50 %, charging and letdown 50 %, spray
closed) and no heat-up-rate limit. Each device's attributions then sum to its action (in
[−1, 1]) less its action in that state: the completeness that ``Attribution.completeness``
reports (integrated gradients' convergence delta, Gauss–Legendre quadrature).

An actor with the cooling interlock (``GoalActor.interlock``) is a network and a rule that
switches at a temperature gap: integrated gradients cannot see a switch, so they are taken
with the interlock off, and what the interlock changes in each action (the action less the
same action without it) is one more input, ``cooling_interlock`` (its own group). The
baseline state is not cooling, so completeness still holds.

>>> from npprl.agents import load_pretrained
>>> from npprl.explain import attribute
>>> agent = load_pretrained()
>>> obs, _ = agent.make_env().reset(seed=0)
>>> why = attribute(agent, obs)
>>> why.top(0, "spray")                # [(input, contribution), ...] largest first
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray

from npprl.agent import AgentCard
from npprl.agents.actor import ActorPolicy
from npprl.envs import mdp
from npprl.envs.core import DEVICE_FEATURES
from npprl.plant import DEFAULT_DEVICES, DEVICES

CURRENT = ("pressure", "level", "temperature")
DEVIATIONS = tuple(f"{name}_deviation" for name in CURRENT)
INTERLOCK_INPUT = "cooling_interlock"
"""The input that carries the cooling interlock's share of each action (module docstring)."""
GROUPS = {
    "pressure": ("pressure", "pressure_deviation", "pressure_change"),
    "level": ("level", "level_deviation", "level_change"),
    "temperature": ("temperature", "temperature_deviation", "temperature_change", "heatup_rate"),
    "limits": ("pt_lower_margin", "pt_upper_margin", "level_lower_margin",
               "level_upper_margin", mdp.RATE_MARGIN_FEATURE),
    "devices": DEVICE_FEATURES,
    "interlock": (INTERLOCK_INPUT,),
}  # fmt: skip
"""Inputs by what they are about (the console's and the plots' grouping). The PT margins are
functions of P and T together, so they are a group of their own: put with pressure, they
cancel much of what temperature contributes."""
REFERENCE_STATE = (27.5, 40.0, 145.0)
"""The baseline's plant state: P [kg/cm²], V [%], T [°C] (the goal scaling's centre)."""
DEFAULT_STEPS = 256
"""Quadrature points: the ReLU and deviation-clip kinks make the error fall as 1/steps
(the shipped npprl 0.4 agent at 256: median 0.0008–0.0026, worst 0.030–0.044; explain.md)."""


def observation_names(card: AgentCard) -> tuple[str, ...]:
    """Names of the ``observation`` features an actor with this card takes, in order."""
    return card.env_config.observation_names


def input_names(card: AgentCard) -> tuple[str, ...]:
    """The attributed inputs: the observation features, current P/V/T, deviations, and the
    cooling interlock for an actor that has one."""
    interlock = (INTERLOCK_INPUT,) if card.cooling_interlock else ()
    return (*observation_names(card), *CURRENT, *DEVIATIONS, *interlock)


def baseline(card: AgentCard) -> dict[str, NDArray[np.float32]]:
    """The documented baseline observation (module docstring) for an actor with this card."""
    state = np.array([REFERENCE_STATE])
    features = mdp.features(state, state, np.zeros(1))[0].astype(np.float64)
    extra: list[float] = []
    if card.observe_devices:
        extra += list(DEFAULT_DEVICES)
    if card.observe_rate_limit:
        extra.append(mdp.RATE_MARGIN_CLIP)
    goal = mdp.normalize_goal(state)[0]
    return {
        "observation": np.concatenate([features, extra]).astype(np.float32),
        "achieved_goal": goal,
        "desired_goal": goal.copy(),
    }


@dataclass(frozen=True)
class Attribution:
    """Integrated-gradient attributions of a batch of decisions."""

    inputs: tuple[str, ...]
    values: NDArray[np.float64]
    """(decisions, devices, inputs): each input's share of each device's action."""
    actions: NDArray[np.float64]
    """(decisions, devices): the actions explained, in [−1, 1]."""
    baseline_actions: NDArray[np.float64]
    """(devices,): the actions in the baseline state."""
    completeness: NDArray[np.float64]
    """(decisions, devices): |sum of attributions − (action − baseline action)|."""

    def top(self, decision: int, device: str, k: int = 3) -> list[tuple[str, float]]:
        """The ``k`` inputs that moved ``device``'s action most at ``decision``, signed."""
        row = self.values[decision, DEVICES.index(device)]
        order = np.argsort(-np.abs(row))[:k]
        return [(self.inputs[j], float(row[j])) for j in order]

    def grouped(self) -> dict[str, NDArray[np.float64]]:
        """(decisions, devices) sums over each of GROUPS (inputs an actor lacks count 0)."""
        out = {}
        for group, names in GROUPS.items():
            idx = [self.inputs.index(n) for n in names if n in self.inputs]
            out[group] = self.values[:, :, idx].sum(axis=-1)
        return out


def _inputs(observation: dict[str, Any]) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """(observation, achieved, deviation) in float64, from float32 observations."""
    obs, achieved, desired = (
        np.atleast_2d(np.asarray(observation[k], dtype=np.float32)).astype(np.float64)
        for k in ("observation", "achieved_goal", "desired_goal")
    )
    return th.as_tensor(obs), th.as_tensor(achieved), th.as_tensor(desired - achieved)


def attribute(
    policy: ActorPolicy, observation: dict[str, Any], steps: int = DEFAULT_STEPS
) -> Attribution:
    """Attributions of the deterministic actions for a single or a batched observation, as
    the agent is given it (``Agent.inputs``: its temperature goal ramped, when it is bound
    to plants under a heat-up-rate limit)."""
    from captum.attr import IntegratedGradients

    if not isinstance(steps, int) or steps < 2:
        raise ValueError(f"steps = {steps!r}: need an integer >= 2")
    observation = policy.inputs(observation)
    actor = copy.deepcopy(policy.actor).double()  # in float64: the agent's own is untouched
    interlock = actor.cooling_interlock
    actor.cooling_interlock = False  # the gradients' part; the interlock's share is added

    def action(obs: th.Tensor, achieved: th.Tensor, deviation: th.Tensor) -> th.Tensor:
        return actor.action(obs, achieved, achieved + deviation)

    inputs = _inputs(observation)
    n = inputs[0].shape[0]
    base = tuple(t.expand(n, -1).contiguous() for t in _inputs(baseline(policy.card)))
    ig = IntegratedGradients(action)
    values = np.empty((n, len(DEVICES), sum(t.shape[1] for t in inputs)))
    delta = np.empty((n, len(DEVICES)))
    for j in range(len(DEVICES)):
        parts, conv = ig.attribute(
            inputs, baselines=base, target=j, n_steps=steps, return_convergence_delta=True
        )
        values[:, j] = th.cat([p.detach() for p in parts], dim=1).numpy()
        delta[:, j] = conv.detach().abs().numpy()
    names = input_names(policy.card)
    with th.no_grad():
        acts = action(*inputs).numpy()
        base_acts = action(*(t[:1] for t in base)).numpy()[0]
        if interlock:
            actor.cooling_interlock = True
            smooth, acts = acts, action(*inputs).numpy()  # (the baseline does not cool)
            values = np.concatenate([values, (acts - smooth)[:, :, None]], axis=2)
            delta = np.abs(values.sum(axis=2) - (acts - base_acts))
    return Attribution(names, values, acts, base_acts, delta)
