"""Controllers an evaluation can run: the pretrained agent, a saved agent, PI, MPC, random,
hold."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from npprl.agents.actor import ActorPolicy
from npprl.agents.checkpoints import read_policy
from npprl.agents.pretrained import PRETRAINED, load_pretrained
from npprl.baselines.pi import PIController
from npprl.control.mpc import MPCController, MPCSettings
from npprl.envs.mdp import FEATURES, actions_from_setpoints
from npprl.envs.rollout import Controller

NAMES = ("pretrained", "pi", "mpc", "random", "hold")


@dataclass(frozen=True)
class ControllerSpec:
    name: str
    act: Controller
    observe_devices: bool
    observe_rate_limit: bool = False


def _actor(policy: ActorPolicy, name: str) -> ControllerSpec:
    return ControllerSpec(
        name,
        lambda obs: policy.predict(obs, deterministic=True)[0],
        policy.observe_devices,
        policy.observe_rate_limit,
    )


def make(
    spec: str, seed: int = 0, heatup_rate_limit_c_per_h: float | None = None
) -> ControllerSpec:
    """'pretrained' (or 'pretrained:NAME' for another shipped agent), 'pi', 'mpc' (it plans
    on the plant: ``run_episodes`` binds it to the batch), 'random', 'hold', or a path: a
    folder with actor.json/actor.pt (as ``npprl train`` writes under RUN/actor), a run
    folder containing one, or one of a run's checkpoints (``RUN/checkpoints/last.pt``: its
    actor in the architecture of ``RUN/actor``, read weights-only).
    ``heatup_rate_limit_c_per_h``: the limit the episodes run under, for the PI, which
    ramps its temperature setpoint under it (the MPC reads it from the batch it is bound to;
    agents see it only through the heat-up-rate feature)."""
    if spec == "pretrained" or spec.startswith("pretrained:"):
        name = spec.partition(":")[2] or PRETRAINED
        return _actor(load_pretrained(name), spec)
    if spec == "pi":
        return ControllerSpec("pi", PIController(None, heatup_rate_limit_c_per_h), False)
    if spec == "mpc":  # seeded per episode, from the episode itself: ``seed`` is not needed
        return ControllerSpec("mpc", MPCController(MPCSettings()), False)
    if spec == "random":
        rng = np.random.default_rng(seed)
        return ControllerSpec(
            "random",
            lambda obs: rng.uniform(-1, 1, (len(obs["observation"]), 5)).astype(np.float32),
            False,
        )
    if spec == "hold":
        # keep every device where the episode started: setpoint = its actual position
        start = len(FEATURES)

        def hold(obs: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
            return actions_from_setpoints(obs["observation"][:, start : start + 5])

        return ControllerSpec("hold", hold, True)
    path = Path(spec)
    try:
        if path.suffix == ".pt" and path.parent.name == "checkpoints":
            return _actor(checkpoint_actor(path.parent.parent, path.stem), spec)
        return _actor(ActorPolicy.load(actor_dir(path)), spec)
    except FileNotFoundError:
        raise ValueError(
            f"controller {spec!r}: use one of {list(NAMES)}, a folder with "
            "actor.json and actor.pt (a run folder of npprl train) or RUN/checkpoints/NAME.pt"
        ) from None


def actor_dir(path: Path) -> Path:
    """The folder holding actor.json and actor.pt: ``path`` itself or ``path/actor``."""
    for candidate in (path, path / "actor"):
        if (candidate / "actor.json").exists() and (candidate / "actor.pt").exists():
            return candidate
    raise FileNotFoundError(f"{path}: no actor.json and actor.pt here or in {path / 'actor'}")


def checkpoint_actor(
    run: Path, checkpoint: str = "last", best: ActorPolicy | None = None
) -> ActorPolicy:
    """The actor of ``RUN/checkpoints/CHECKPOINT.pt`` in the architecture of ``RUN/actor``
    (``best``: that actor, loaded already)."""
    best = best or ActorPolicy.load(run / "actor")
    actor = copy.deepcopy(best.actor)
    try:
        actor.load_sb3(read_policy(run / "checkpoints" / f"{checkpoint}.pt"))
    except RuntimeError as exc:
        raise ValueError(
            f"{run}/checkpoints/{checkpoint}.pt: its actor does not fit {run}/actor ({exc})"
        ) from None
    return ActorPolicy(actor, {**best.card, "checkpoint": checkpoint})
