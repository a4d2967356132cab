"""A first-order command filter: each decision moves every device's setpoint only a fraction
``gain`` of the way from where the device is to where the controller asks for it.

    from npprl.control.command import command_filter
    run_episodes(controller, seeds, options, action_filter=command_filter(0.5))
    npprl evaluate --controller pretrained --suite robustness --command-gain 0.5

A controller that re-decides every minute from noisy or jittery inputs moves its devices
back and forth; the filter low-passes its commands with a time constant of about
``decision / gain`` (60 s / 0.5: two minutes), far below the plant's (tens of minutes for
pressure and level, hours for temperature). It reads the devices' true positions from the
plant (the agent's observation carries them too), so it is the same for every controller
and needs no state of its own: the same observation and plant give the same command.
``gain`` 1 is the controller unchanged. It is a deployment option: an agent trained without
it has not learnt the slower devices it makes (docs/results.md measures what it does).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from npprl.envs import mdp
from npprl.envs.core import HeatupCore
from npprl.envs.rollout import ActionFilter

GAIN_RANGE = (0.01, 1.0)
"""Allowed gains (a gain of 0 would never move a device)."""


def check_gain(gain: float) -> float:
    """``gain`` as a float in GAIN_RANGE, or a ValueError naming it and the range."""
    return mdp.number_in("command gain", gain, *GAIN_RANGE)


def filtered(
    actions: NDArray[np.float32], positions: NDArray[np.float64], gain: float
) -> NDArray[np.float32]:
    """(n, 5) actions in [−1, 1] moved ``gain`` of the way from the (n, 5) device positions
    in [0, 1] (as actions: 2 p − 1) towards them."""
    here = mdp.actions_from_setpoints(positions)
    out: NDArray[np.float32] = (here + np.float32(gain) * (np.clip(actions, -1, 1) - here)).astype(
        np.float32
    )
    return out


def command_filter(gain: float) -> ActionFilter:
    """An ``action_filter`` for ``run_episodes``; ended episodes pass unchanged."""
    g = check_gain(gain)

    def unchanged(
        actions: NDArray[np.float32], core: HeatupCore, active: NDArray[np.bool_]
    ) -> NDArray[np.float32]:
        return actions

    if g == 1.0:
        return unchanged

    def apply(
        actions: NDArray[np.float32], core: HeatupCore, active: NDArray[np.bool_]
    ) -> NDArray[np.float32]:
        out = filtered(actions, core.plant.devices, g)
        return np.where(active[:, None], out, actions).astype(np.float32)

    return apply


__all__ = ("GAIN_RANGE", "check_gain", "command_filter", "filtered")
