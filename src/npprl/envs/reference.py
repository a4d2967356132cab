"""A rate-aware temperature reference: under a heat-up-rate limit, the temperature goal a
controller is given rises along a ramp below the limit instead of jumping to the target.

    from npprl.envs.reference import TemperatureRamp, ramped
    controller = ramped(agent_fn, fraction=0.85, limit_c_per_h=28.0)
    npprl evaluate --controller RUN --suite tech-spec --temperature-ramp 0.85

An operator heats up along a planned rate; the PI controller does the same with its
temperature setpoint (``npprl.baselines.pi``). A goal-conditioned agent given the final
target heats as fast as the limit lets it, then holds while the one-hour window slides on
(docs/results.md, "why tech-spec travels twice the PI's"): holding costs valve strokes.
Given the ramp as its goal, the same agent follows it. The ramp starts at the measured
temperature on the first decision, rises by ``fraction × limit`` per hour (one sixtieth of
that per 60-s decision) while the target is above it, and is the target as soon as the
target is not above it (a target lowered, or reached). Pressure and level goals pass
unchanged, and without a limit the controller is unchanged. The episodes are scored on the
operator's target, never on the ramp.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from npprl.envs.mdp import denormalize_goal, normalize_goal
from npprl.envs.rollout import Controller

RAMP_RANGE = (0.1, 1.0)
"""Allowed ramp rates, as a fraction of the heat-up-rate limit."""


def check_ramp(fraction: float) -> float:
    """``fraction`` as a float, or a ValueError naming it and the allowed range."""
    lo, hi = RAMP_RANGE
    try:
        value = float(fraction)
    except (TypeError, ValueError):
        raise ValueError(
            f"temperature ramp = {fraction!r}: must be a number in [{lo}, {hi}]"
        ) from None
    if not lo <= value <= hi:  # also refuses NaN
        raise ValueError(
            f"temperature ramp = {fraction!r}: must be in [{lo}, {hi}] (a fraction of the "
            "heat-up-rate limit)"
        )
    return value


def rise_per_decision_c(
    fraction: float | NDArray[np.float64], limit_c_per_h: float | NDArray[np.float64]
) -> Any:
    """The rise of a ramp at ``fraction`` of ``limit_c_per_h`` per 60-s decision [°C]."""
    return fraction * limit_c_per_h / 60.0


def advance(
    start: NDArray[np.float64], target: NDArray[np.float64], rise_c: float | NDArray[np.float64]
) -> NDArray[np.float64]:
    """The ramp after one decision from ``start``: up by ``rise_c`` while the target is above
    it (never past the target), the target itself as soon as it is not above."""
    out: NDArray[np.float64] = np.where(target > start, np.minimum(target, start + rise_c), target)
    return out


class TemperatureRamp:
    """The ramped temperature setpoint [°C] of each environment of a batch.

    ``step(current, target)`` takes the measured and the target temperatures (n,) and
    returns the ramp after this decision. The first call, or one with another batch size,
    starts every ramp at ``current``; ``reset(mask)`` restarts those masked."""

    def __init__(self, fraction: float, limit_c_per_h: float) -> None:
        self.fraction = check_ramp(fraction)
        self.limit_c_per_h = float(limit_c_per_h)
        self.value = np.zeros(0)
        """The ramp per env after the last decision (NaN: start from the measurement)."""

    @property
    def step_c(self) -> float:
        """The rise of the ramp per 60-s decision [°C]."""
        return float(rise_per_decision_c(self.fraction, self.limit_c_per_h))

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        if mask is None:
            self.value[:] = np.nan
        else:
            self.value[mask] = np.nan

    def step(
        self, current: NDArray[np.float64], target: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        if self.value.shape != current.shape:
            self.value = np.full(current.shape, np.nan)
        start = np.where(np.isnan(self.value), current, self.value)
        self.value = advance(start, target, self.step_c)
        return self.value.copy()


def ramped(controller: Controller, fraction: float, limit_c_per_h: float | None) -> Controller:
    """``controller`` given the ramp of ``TemperatureRamp`` as its temperature goal under
    ``limit_c_per_h`` (None: ``controller`` itself). For batched observations, as
    ``run_episodes`` steps them; build a new one per set of episodes."""
    ramp_fraction = check_ramp(fraction)
    if limit_c_per_h is None:
        return controller
    ramp = TemperatureRamp(ramp_fraction, limit_c_per_h)

    def act(obs: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        current = denormalize_goal(np.atleast_2d(obs["achieved_goal"]))
        target = denormalize_goal(np.atleast_2d(obs["desired_goal"]))
        target[:, 2] = ramp.step(current[:, 2], target[:, 2])
        goal = normalize_goal(target)
        return controller({**obs, "desired_goal": goal.reshape(np.shape(obs["desired_goal"]))})

    return act
