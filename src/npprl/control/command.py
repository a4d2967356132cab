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
``gain`` 1 is the controller unchanged. Here it is a deployment option, put in front of any
controller (an agent trained without it has not learnt the slower devices it makes;
docs/results.md measures what it does). An agent can also be trained with it in the loop
(preset ``command_gain``): then the filter is part of the agent, kept in its actor.json and
applied by the actor itself from the positions it observes (``GoalActor.command``), so
``--command-gain`` here would filter it a second time.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from npprl.envs.core import HeatupCore
from npprl.envs.mdp import GAIN_RANGE, check_gain, filtered
from npprl.envs.rollout import ActionFilter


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
