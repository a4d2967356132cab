"""What holding a device would have done: the agent's next minutes, and the same minutes with
one device held where it is now while the agent keeps deciding the other four.

Both futures start from an exact copy of the live episode (``HeatupCore.branches``: plant
state, targets, heat-up-rate limit) and run the deterministic agent in closed loop, so the
difference is the held device's doing (its direct effect and the agent's reaction to it).
The live episode is not touched. With a ``shield``, both futures run shielded, as the
console runs the live plant when its shield is on: the shield may then move the held device
too, and each future counts the decisions it changed.

>>> from npprl.explain import counterfactual
>>> what_if = counterfactual(agent, env.unwrapped.core, device="spray", minutes=30)
>>> what_if.summary()      # end values, violations, in each future
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from npprl.agent import Agent
from npprl.control.shield import Shield
from npprl.envs import mdp
from npprl.envs.core import HeatupCore
from npprl.plant import DEVICES
from npprl.protocol import DECISION_S

BRANCHES = ("agent", "held")


@dataclass(frozen=True)
class Counterfactual:
    device: str
    held_at: float
    """The held device's position [0, 1]."""
    time_s: NDArray[np.float64]
    """(decisions + 1,): plant time of each sample, from now."""
    values: NDArray[np.float64]
    """(2, decisions + 1, 3): P, V, T of the agent's future and of the held one."""
    setpoints: NDArray[np.float64]
    """(2, decisions, 5): the setpoints each future acted with."""
    violation: tuple[str | None, str | None]
    """The violation that ended each future, if one did."""
    target: NDArray[np.float64]
    """(3,): the target now."""
    shielded: bool = False
    """Whether a shield filtered both futures' actions."""
    interventions: tuple[int, int] = (0, 0)
    """Decisions the shield changed in each future."""

    def summary(self) -> dict[str, Any]:
        """JSON-able: the end state of each future, its violation, and the difference."""
        end = self.values[:, -1]
        out: dict[str, Any] = {
            "device": self.device,
            "held_at": self.held_at,
            "minutes": float(self.time_s[-1] - self.time_s[0]) / 60.0,
            "shielded": self.shielded,
        }
        for b, name in enumerate(BRANCHES):
            out[name] = {
                **dict(zip(mdp.TARGET_KEYS, end[b].round(3).tolist(), strict=True)),
                "violation": self.violation[b],
                "shield_interventions": self.interventions[b],
                "objectives_met": dict(
                    zip(
                        mdp.OBJECTIVES,
                        (np.abs(end[b] - self.target) < mdp.TOLERANCE).tolist(),
                        strict=True,
                    )
                ),
            }
        out["held_minus_agent"] = dict(
            zip(mdp.TARGET_KEYS, (end[1] - end[0]).round(3).tolist(), strict=True)
        )
        return out


def counterfactual(
    policy: Any,
    core: HeatupCore,
    index: int = 0,
    device: str = "spray",
    minutes: int = 30,
    shield: Shield | None = None,
) -> Counterfactual:
    """The two futures of sub-environment ``index`` of ``core`` over ``minutes`` (each a
    decision): the agent as it is, and the agent with ``device`` held at its current
    position. ``policy.predict(obs)`` acts (any npprl actor, or a controller with that
    method); ``core`` must give the observation it was trained on. ``shield`` filters both
    futures' actions (pass a fresh one: its counts grow with every decision it checks)."""
    if device not in DEVICES:
        raise ValueError(f"device = {device!r}: use one of {list(DEVICES)}")
    if not isinstance(minutes, int) or not 1 <= minutes <= 360:
        raise ValueError(f"minutes = {minutes!r}: allowed range is [1, 360]")
    j = DEVICES.index(device)
    futures = core.branches(index, len(BRANCHES))
    if isinstance(policy, Agent):  # each future continues the agent's ramp from now
        policy = policy.fork(futures, index)
    held_at = float(core.plant.devices[index, j])
    n = minutes * 60 // DECISION_S
    values = np.empty((2, n + 1, 3))
    setpoints = np.empty((2, n, len(DEVICES)))
    time_s = np.empty(n + 1)
    violation: list[str | None] = [None, None]
    alive = np.ones(2, dtype=bool)
    interventions = np.zeros(2, dtype=np.int64)
    values[:, 0] = futures.values()
    time_s[0] = futures.plant.time_s[0]
    for t in range(n):
        actions, _ = policy.predict(futures.observation(), deterministic=True)
        actions = np.array(actions, dtype=np.float64)
        actions[1, j] = 2.0 * held_at - 1.0
        if shield is not None:
            actions, decision = shield.filter_actions(futures.plant, actions, alive)
            actions = actions.astype(np.float64)
            interventions += decision.intervened
        result = futures.step(actions)
        setpoints[:, t] = mdp.setpoints_from_actions(actions)
        now = futures.values()
        for b in np.flatnonzero(alive & result.terminated).tolist():
            violation[b] = result.reading.infos()[b]["violation"] or "model_validity"
        values[:, t + 1] = np.where(alive[:, None], now, values[:, t])
        alive &= ~result.terminated
        time_s[t + 1] = futures.plant.time_s[0]
    return Counterfactual(
        device,
        held_at,
        time_s,
        values,
        setpoints,
        (violation[0], violation[1]),
        core.targets[index].copy(),
        shield is not None,
        (int(interventions[0]), int(interventions[1])),
    )
