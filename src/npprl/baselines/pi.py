"""The multi-loop PI controller a plant engineer would write for this operation.

* pressure -> heater and spray, split range: one PI output u; heater = u for u > 0, spray =
  −u for u < 0 (the heater demand stages the backup banks, so u near 0 means no heat);
* level -> charging, around a fixed letdown bias; while the level is below its target
  (charging, so cold water surges in), a heater feedforward proportional to the level error
  heats the insurge, as the plant's own logic energises the backup banks on a level
  deviation (``insurge_heater_per_pct``);
* temperature -> RHR Hx discharge valve (more Hx flow cools); under a heat-up-rate limit
  (``heatup_rate_limit_c_per_h``) the temperature setpoint ramps up at a fraction of it, as
  an operator heats up along a planned rate.

The pressure setpoint is held ``pt_margin_kgcm2`` inside the PT curve at the current
temperature (an engineer would not chase a target the limits forbid yet).

Anti-windup by conditional integration: the integral stops growing while the output is
saturated in the direction the error pushes. One set of gains for every scenario, tuned on
the model by ``python -m scripts.tune`` (docs/results.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from npprl.envs.mdp import actions_from_setpoints, denormalize_goal
from npprl.envs.reference import TemperatureRamp
from npprl.plant import pt_bounds


@dataclass(frozen=True)
class PIGains:
    """Gains per 60-s step; errors in kg/cm², %, °C; outputs in setpoint units [0, 1].

    Defaults: the result of ``python -m scripts.tune --episodes 30 --rounds 1``
    from the hand-set start (0.15, 0.02, 0.05, 0.004, 0.06, 0.004) on the plant with staged
    backup heaters (docs/results.md)."""

    pressure_kp: float = 0.3
    pressure_ki: float = 0.04
    level_kp: float = 0.1
    level_ki: float = 0.008
    temperature_kp: float = 0.12
    temperature_ki: float = 0.002
    letdown_bias: float = 0.5
    charging_bias: float = 0.5
    rhr_bias: float = 0.5
    pt_margin_kgcm2: float = 1.5
    insurge_heater_per_pct: float = 0.1
    """Heater demand added per % of level below its target (capped at full heat)."""
    heatup_ramp_fraction: float = 0.8
    """Under a heat-up-rate limit, the temperature setpoint rises at this fraction of it
    (``npprl.envs.reference.TemperatureRamp``)."""


class PIController:
    """Batched multi-loop PI: call it with a batched observation, get actions in [−1, 1].

    Keeps one integrator per sub-environment; ``reset(mask)`` clears them (done by the first
    call and whenever the batch size changes)."""

    def __init__(
        self, gains: PIGains | None = None, heatup_rate_limit_c_per_h: float | None = None
    ) -> None:
        self.gains = gains or PIGains()
        self.integral = np.zeros((0, 3))
        self.ramp = (
            None
            if heatup_rate_limit_c_per_h is None
            else TemperatureRamp(self.gains.heatup_ramp_fraction, heatup_rate_limit_c_per_h)
        )
        """The ramped temperature setpoint under a heat-up-rate limit (None: no limit)."""

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        if mask is None:
            self.integral[:] = 0.0
        else:
            self.integral[mask] = 0.0
        if self.ramp is not None:
            self.ramp.reset(mask)

    def __call__(self, obs: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        current = denormalize_goal(np.atleast_2d(obs["achieved_goal"]))
        target = denormalize_goal(np.atleast_2d(obs["desired_goal"]))
        n = current.shape[0]
        if self.integral.shape[0] != n:
            self.integral = np.zeros((n, 3))  # the ramp restarts by itself
        g = self.gains
        if self.ramp is not None:
            # heat up along a ramp below the limit
            target = target.copy()
            target[:, 2] = self.ramp.step(current[:, 2], target[:, 2])
        lower, upper = pt_bounds(current[:, 2])
        target = target.copy()
        target[:, 0] = np.clip(
            target[:, 0],
            lower + g.pt_margin_kgcm2,
            np.maximum(upper - g.pt_margin_kgcm2, lower + g.pt_margin_kgcm2),
        )
        error = target - current
        kp = np.array([g.pressure_kp, g.level_kp, g.temperature_kp])
        ki = np.array([g.pressure_ki, g.level_ki, g.temperature_ki])
        bias = np.array([0.0, g.charging_bias, g.rhr_bias])
        sign = np.array([1.0, 1.0, -1.0])  # more RHR flow lowers temperature
        lo = np.array([-1.0, 0.0, 0.0])
        out = bias + sign * (kp * error + self.integral)
        proposed = self.integral + ki * error
        trial = bias + sign * (kp * error + proposed)
        # integrate unless that pushes a saturated output further out
        windup = ((trial > 1.0) & (trial > out)) | ((trial < lo) & (trial < out))
        self.integral = np.where(windup, self.integral, proposed)
        out = np.clip(bias + sign * (kp * error + self.integral), lo, 1.0)
        setpoints = np.empty((n, 5))
        setpoints[:, 0] = out[:, 1]  # charging
        setpoints[:, 1] = g.letdown_bias
        feedforward = g.insurge_heater_per_pct * np.maximum(error[:, 1], 0.0)
        setpoints[:, 2] = np.clip(np.maximum(out[:, 0], 0.0) + feedforward, 0.0, 1.0)  # heater
        setpoints[:, 3] = out[:, 2]  # RHR Hx discharge
        setpoints[:, 4] = np.clip(-out[:, 0], 0.0, 1.0)  # spray
        action = actions_from_setpoints(setpoints)
        return action[0] if np.ndim(obs["achieved_goal"]) == 1 else action
