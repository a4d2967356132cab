"""Run an exported actor without PyTorch: onnxruntime and NumPy only.

    from npprl.deploy import load_onnx_pretrained
    agent = load_onnx_pretrained()            # the shipped agent's actor.onnx
    env = agent.make_env()                    # the environment it was trained for
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)

``npprl export`` writes such files (``npprl.agents.onnx_export``); this module imports
neither torch nor Stable-Baselines3. Needs ``onnxruntime`` (the ``onnx`` extra).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from npprl.envs.reference import check_ramp
from npprl.registration import ENV_ID

CARD_KEY = "npprl.card"
INPUTS = ("observation", "achieved_goal", "desired_goal")
PRETRAINED_DIR = Path(__file__).parent / "agents" / "pretrained"


def env_kwargs(card: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of ``gymnasium.make(ENV_ID, ...)`` an actor with this card
    needs: its observation layout (whether it sees the device positions, and the margin to
    a heat-up-rate limit; cards from before the latter have no key for it: False)."""
    return {
        "observe_devices": bool(card["observe_devices"]),
        "observe_rate_limit": bool(card.get("observe_rate_limit", False)),
    }


def make_env(card: dict[str, Any], **overrides: Any) -> gym.Env[Any, Any]:
    """The environment the actor with this card acts in; ``overrides`` go to
    ``gymnasium.make`` too (e.g. ``heatup_rate_limit_c_per_h``)."""
    import npprl  # noqa: F401  (registers the environments)

    return gym.make(ENV_ID, **{**env_kwargs(card), **overrides})


def interlock_of(card: dict[str, Any]) -> bool:
    """Whether an actor card asks for the cooling interlock (``cooling_interlock``; cards
    before npprl 0.7 have none: False); anything but true or false is a ValueError."""
    value = card.get("cooling_interlock", False)
    if not isinstance(value, bool):
        raise ValueError(f"cooling_interlock = {value!r}: must be true or false")
    return value


class CardPolicy:
    """What every npprl actor (torch or ONNX) knows of itself: its card, and so the
    environment it needs and the observation size it takes."""

    card: dict[str, Any]

    @property
    def observe_devices(self) -> bool:
        return bool(env_kwargs(self.card)["observe_devices"])

    @property
    def observe_rate_limit(self) -> bool:
        return bool(env_kwargs(self.card)["observe_rate_limit"])

    @property
    def temperature_ramp(self) -> float | None:
        """The rate-aware temperature reference the actor ships with (its card's
        ``temperature_ramp``: the ramp rate as a fraction of a heat-up-rate limit; None:
        none), which ``npprl evaluate`` applies under a limit (``npprl.envs.reference``)."""
        value = self.card.get("temperature_ramp")
        return None if value is None else check_ramp(value)

    @property
    def cooling_interlock(self) -> bool:
        """Whether the actor acts through its heater-spray interlock while cooling (its
        card's ``cooling_interlock``; in the network's PyTorch module and ONNX graph alike,
        so ``predict`` applies it)."""
        return interlock_of(self.card)

    def make_env(self, **overrides: Any) -> gym.Env[Any, Any]:
        """The environment this actor was trained for (``make_env`` of its card)."""
        return make_env(self.card, **overrides)

    def check_observation(self, size: int, expected: int) -> None:
        """A ValueError that says how to get the right environment, for the wrong size."""
        if size != expected:
            raise ValueError(
                f"observation of size {size}: this actor was trained on {expected} features; "
                f"make its environment with make_env() (gymnasium.make({ENV_ID!r}, "
                + ", ".join(f"{k}={v}" for k, v in env_kwargs(self.card).items())
                + "))"
            )


class OnnxPolicy(CardPolicy):
    """``predict(obs, deterministic=True)`` of an exported actor, for a single or a batched
    Dict observation, as ``npprl.agents.ActorPolicy`` gives it (deterministic only: the
    file holds the mean action)."""

    def __init__(self, path: str | Path, threads: int = 1) -> None:
        try:
            import onnxruntime as ort
        except ImportError:
            raise ImportError(
                'running an ONNX actor needs onnxruntime: pip install -e ".[onnx]"'
            ) from None
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such file")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(
                str(self.path), options, providers=["CPUExecutionProvider"]
            )
            meta = self.session.get_modelmeta().custom_metadata_map
            self.card: dict[str, Any] = json.loads(meta[CARD_KEY])
            env_kwargs(self.card)
        except Exception as exc:  # not ONNX, truncated, or not written by npprl export
            first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else ""
            raise ValueError(
                f"{self.path}: not an actor written by npprl export ({type(exc).__name__}: {first})"
            ) from None
        shape = self.session.get_inputs()[0].shape
        self.observation_dim = int(shape[1])

    def predict(
        self,
        observation: dict[str, Any],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        if not deterministic:
            raise ValueError("an exported actor holds the deterministic action only")
        arrays = {k: np.atleast_2d(np.asarray(observation[k], dtype=np.float32)) for k in INPUTS}
        single = np.asarray(observation["observation"]).ndim == 1
        self.check_observation(arrays["observation"].shape[-1], self.observation_dim)
        (action,) = self.session.run(["action"], arrays)
        out = np.asarray(action, dtype=np.float32)
        return (out[0] if single else out), None


def load_onnx(path: str | Path) -> OnnxPolicy:
    """An exported actor (a file of ``npprl export``)."""
    return OnnxPolicy(path)


def load_onnx_pretrained(name: str = "fast") -> OnnxPolicy:
    """The shipped agent's ONNX file (``npprl/agents/pretrained/NAME/actor.onnx``)."""
    path = PRETRAINED_DIR / name / "actor.onnx"
    if not path.exists():
        raise FileNotFoundError(f"no ONNX file for the pretrained agent {name!r} ({path})")
    return OnnxPolicy(path)
