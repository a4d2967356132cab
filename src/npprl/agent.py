"""The agent: a network, the rules its card names, and one ``act`` that applies them.

    from npprl.agents import load_pretrained      # or npprl.deploy.load_onnx_pretrained()
    agent = load_pretrained()
    env = agent.make_env(heatup_rate_limit_c_per_h=28.0)   # bound: the agent reads the limit
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)

What the shipped agent is, beyond its network, is written in its card (``actor.json``, read
into a frozen ``AgentCard`` and checked once) and applied by ``Agent.act`` alone, in this
order, on every path that runs it (``npprl evaluate``, ``predict`` on ``make_env``, the ONNX
agent of ``npprl.deploy``, the console, ``npprl explain``, the shield wrappers):

1. **temperature ramp** (``temperature_ramp``: a fraction of the heat-up-rate limit): under
   the limit of the episode the agent's environment runs (read from the environment it is
   bound to, never from the caller), the temperature goal the network is given rises from
   the measured temperature by that fraction of the limit per hour instead of jumping to
   the target (``npprl.envs.reference``). Without a limit, or unbound, the goal is the
   operator's target.
2. **network**: tanh of the SAC actor's mean (with noise: a stochastic action), in a
   backend's arithmetic: ``npprl.inference``'s fixed order (the PyTorch actor), or
   onnxruntime's (an exported file).
3. **cooling interlock** (``cooling_interlock``): while the temperature goal is more than
   ``COOLING_BAND_C`` below the measured temperature, heater and spray setpoints are both
   lowered by the lesser of the two (heating what the spray cools is waste).
4. **command filter** (``command_gain`` < 1): each device moves that fraction of the way from
   the position it observes towards the action (``npprl.envs.mdp.filtered``).

Rules 3 and 4 are elementwise float32 operations: the same bits on every CPU. Changing a rule
for an experiment is ``agent.replace(cooling_interlock=False)`` (a new agent with a new card;
the network is shared), never a flag switched on a live one. This module imports neither
torch nor Stable-Baselines3.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, Self

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from npprl.envs import mdp
from npprl.envs.core import HeatupConfig, HeatupCore
from npprl.envs.reference import advance, check_ramp, rise_per_decision_c
from npprl.protocol import DECISION_S
from npprl.registration import ENV_ID

MAX_OBSERVATION_DIM = 256
MAX_LAYERS = 8
MAX_WIDTH = 4096
COOLING_BAND_C = float(mdp.TOLERANCE[2])
"""How far [°C] the temperature goal must be below the measured temperature for the cooling
interlock to act: the temperature objective's band."""
ARCHITECTURE = ("observation_dim", "hidden")
INPUTS = ("observation", "achieved_goal", "desired_goal")
"""The network's inputs, in order (the keys of a goal observation)."""


def _integer(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{name} = {value!r}: allowed integers {lo}..{hi}")
    return value


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name} = {value!r}: must be true or false")
    return value


def check_architecture(observation_dim: Any, hidden: Any) -> tuple[int, list[int]]:
    """``observation_dim`` and ``hidden`` of a network, checked before anything is
    allocated: a card asking for a network of absurd size is refused, naming the value and
    the range."""
    _integer("observation_dim", observation_dim, 1, MAX_OBSERVATION_DIM)
    if not isinstance(hidden, list | tuple) or not len(hidden) <= MAX_LAYERS:
        raise ValueError(
            f"hidden = {hidden!r}: must be a list of 0..{MAX_LAYERS} layer widths (0: linear)"
        )
    for width in hidden:
        _integer("hidden width", width, 1, MAX_WIDTH)
    return observation_dim, list(hidden)


@dataclass(frozen=True)
class AgentCard:
    """Everything an agent is besides its weights, checked when it is made (``actor.json``
    holds it; ``from_dict`` reads one, ``to_dict`` writes it back)."""

    observation_dim: int
    """Observation features the network takes (``HeatupConfig.observation_size``)."""
    hidden: tuple[int, ...]
    """Widths of the hidden layers."""
    observe_devices: bool
    """Its observation holds the five device positions (``HeatupConfig.observe_devices``)."""
    observe_rate_limit: bool = False
    """Its observation holds the margin to the heat-up-rate limit (cards before npprl 0.7:
    False)."""
    command_gain: float = 1.0
    """The command filter's gain (1: none; cards before npprl 0.6: none)."""
    temperature_ramp: float | None = None
    """The temperature goal's ramp under a heat-up-rate limit, as a fraction of the limit
    (None: none)."""
    cooling_interlock: bool = False
    """The heater-spray interlock while cooling (cards before npprl 0.7: off)."""
    provenance: Mapping[str, Any] = field(default_factory=dict)
    """Everything else the card says (preset, seed, timesteps, command, train_wall_s,
    checkpoint, ...), as written: it does not change how the agent acts."""

    def __post_init__(self) -> None:
        _, hidden = check_architecture(self.observation_dim, self.hidden)
        object.__setattr__(self, "hidden", tuple(hidden))
        _flag("observe_devices", self.observe_devices)
        _flag("observe_rate_limit", self.observe_rate_limit)
        _flag("cooling_interlock", self.cooling_interlock)
        gain = mdp.check_gain(self.command_gain, self.observe_devices, "command_gain")
        object.__setattr__(self, "command_gain", gain)
        if self.temperature_ramp is not None:
            object.__setattr__(self, "temperature_ramp", check_ramp(self.temperature_ramp))
        if self.observation_dim != self.env_config.observation_size:
            raise ValueError(
                f"observation_dim = {self.observation_dim}: an agent with observe_devices = "
                f"{self.observe_devices} and observe_rate_limit = {self.observe_rate_limit} "
                f"takes {self.env_config.observation_size} features"
            )
        object.__setattr__(self, "provenance", dict(self.provenance))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AgentCard:
        """A card from its JSON form; a missing or wrong field is a ValueError naming it."""
        if not isinstance(data, Mapping):
            raise ValueError(f"an agent card is a JSON object, not {type(data).__name__}")
        missing = [k for k in (*ARCHITECTURE, "observe_devices") if k not in data]
        if missing:
            raise ValueError(f"an agent card needs {missing}")
        known = {f.name for f in dataclasses.fields(cls)} - {"provenance"}
        hidden = data["hidden"]
        return cls(
            **{k: v for k, v in data.items() if k in known and k != "hidden"},
            hidden=tuple(hidden) if isinstance(hidden, list) else hidden,
            provenance={k: v for k, v in data.items() if k not in known},
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``from_dict`` reads it back to an equal card)."""
        out: dict[str, Any] = dict(self.provenance)
        for f in dataclasses.fields(self):
            if f.name != "provenance":
                value = getattr(self, f.name)
                out[f.name] = list(value) if f.name == "hidden" else value
        return out

    def replace(self, **changes: Any) -> AgentCard:
        """This card with ``changes`` (checked as a new card is); provenance fields go into
        ``provenance``."""
        known = {f.name for f in dataclasses.fields(self)}
        extra = {k: v for k, v in changes.items() if k not in known}
        fields = {k: v for k, v in changes.items() if k in known}
        if extra:
            fields["provenance"] = {**self.provenance, **fields.get("provenance", {}), **extra}
        return dataclasses.replace(self, **fields)

    @property
    def env_config(self) -> HeatupConfig:
        """The environment's observation layout this agent needs (other settings default)."""
        return HeatupConfig(**self.env_kwargs)

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of ``gymnasium.make(ENV_ID, ...)`` (and of every npprl
        environment front end) for this agent's observation."""
        return {
            "observe_devices": self.observe_devices,
            "observe_rate_limit": self.observe_rate_limit,
        }

    @property
    def device_column(self) -> int | None:
        """Where the device positions start in the observation (None: not observed)."""
        return self.env_config.device_column


class Network(Protocol):
    """A backend of the agent's network: the squashed action tanh(mean) (or, with
    ``noise`` (n, 5) standard normal, tanh(mean + noise x std)) for (n, ...) float32 inputs."""

    def squashed(
        self,
        observation: NDArray[np.float32],
        achieved: NDArray[np.float32],
        desired: NDArray[np.float32],
        noise: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]: ...


def interlocked(
    action: NDArray[np.float32], achieved: NDArray[np.float32], desired: NDArray[np.float32]
) -> NDArray[np.float32]:
    """(n, 5) actions with the cooling interlock: where the temperature goal is more than
    COOLING_BAND_C below the measured temperature, heater and spray setpoints ((a + 1) / 2)
    both lowered by the lesser of them (so the action by twice it); elsewhere clipped only."""
    a = np.clip(action, np.float32(-1.0), np.float32(1.0))
    gap_c = (desired[:, 2:3] - achieved[:, 2:3]) * np.float32(mdp.GOAL_HALF_RANGE[2])
    cooling = (gap_c < np.float32(-COOLING_BAND_C)).astype(np.float32)
    heater, spray = mdp.HEATER, mdp.SPRAY
    twice_overlap = np.minimum(a[:, heater : heater + 1], a[:, spray : spray + 1]) + np.float32(1)
    mask = np.zeros(a.shape[1], np.float32)
    mask[[heater, spray]] = 1.0
    out: NDArray[np.float32] = a - twice_overlap * cooling * mask
    return out


class Ramp:
    """The temperature ramp of each plant of a batch, kept per plant time: a second call at
    the same plant time gives the same goal (explaining a decision does not move it), a
    plant time that went back, or jumped by more than a decision, starts it again from the
    measured temperature (a new episode; the agent taking over from another controller)."""

    def __init__(self) -> None:
        self.time_s = np.zeros(0)
        self.base = np.zeros(0)  # the ramp before the decision at time_s (NaN: start)
        self.value = np.zeros(0)  # after it

    def take(self, other: Ramp, index: int, n: int) -> None:
        """Plant ``index`` of ``other``'s ramp, for ``n`` copies of that plant."""
        for name in ("time_s", "base", "value"):
            setattr(self, name, np.repeat(getattr(other, name)[index : index + 1], n))

    def step(
        self,
        time_s: NDArray[np.float64],
        step_c: NDArray[np.float64],
        current: NDArray[np.float64],
        target: NDArray[np.float64],
        commit: bool = True,
    ) -> NDArray[np.float64]:
        """The ramp after a decision at ``time_s`` (n,); kept only with ``commit`` (a
        decision taken, not one looked at)."""
        n = len(time_s)
        if self.time_s.shape != (n,):
            self.time_s, self.base, self.value = (
                np.full(n, -1.0),
                np.full(n, np.nan),
                np.full(n, np.nan),
            )
        gap = time_s - self.time_s
        restart = (time_s <= 0.0) | (gap < 0.0) | (gap > 1.5 * DECISION_S)
        base = np.where(restart, np.nan, np.where(gap == 0.0, self.base, self.value))
        value = advance(np.where(np.isnan(base), current, base), target, step_c)
        if commit:
            self.time_s, self.base, self.value = time_s.copy(), base, value
        return value


def _noise(card: AgentCard) -> np.random.Generator:
    """The generator of a stochastic agent's noise, seeded by its training seed."""
    return np.random.default_rng(int(card.provenance.get("seed", 0)))


class Agent:
    """A network and its card's rules; see the module docstring. ``agent(obs)`` is a
    batched ``Controller`` (``npprl.envs.rollout``); ``predict`` follows SB3's signature for a
    single or a batched Dict observation; ``bind`` (``PlantBound``) gives it the plants it
    acts on, so that it reads their heat-up-rate limits."""

    def __init__(self, card: AgentCard, network: Network) -> None:
        self.card = card
        self.network = network
        self._rng = _noise(card)
        self._core: HeatupCore | None = None
        self._ramp = Ramp()

    # ------------------------------------------------------------------ what it is
    @property
    def observe_devices(self) -> bool:
        return self.card.observe_devices

    @property
    def observe_rate_limit(self) -> bool:
        return self.card.observe_rate_limit

    @property
    def temperature_ramp(self) -> float | None:
        return self.card.temperature_ramp

    @property
    def cooling_interlock(self) -> bool:
        return self.card.cooling_interlock

    def replace(self, **changes: Any) -> Self:
        """A new, unbound agent with ``card.replace(**changes)`` and this network (the
        architecture cannot change: it is the network's)."""
        card = self.card.replace(**changes)
        if (card.observation_dim, card.hidden) != (self.card.observation_dim, self.card.hidden):
            raise ValueError(f"{sorted(changes)}: the architecture is the network's own")
        new = copy.copy(self)
        new.card = card
        new._core, new._ramp = None, Ramp()
        new._rng = _noise(card)
        new._rebuilt()
        return new

    def _rebuilt(self) -> None:
        """Hook for a backend that mirrors the rules elsewhere (the PyTorch twin)."""

    # ------------------------------------------------------------------ where it acts
    def bind(self, core: HeatupCore, active: NDArray[np.bool_] | None = None) -> None:
        """Act on the plants of ``core`` from now on (``run_episodes`` binds before every
        decision; ``make_env`` and ``bind_env`` bind once)."""
        self._core = core

    def bind_env(self, env: Any) -> Any:
        """Bind to the plants of ``env`` (a Gymnasium environment or vector environment, or
        an SB3 VecEnv, of npprl, wrapped or not) and return it."""
        self.bind(core_of(env))
        return env

    def make_env(self, **overrides: Any) -> gym.Env[Any, Any]:
        """The environment this agent was trained for (``overrides`` go to
        ``gymnasium.make`` too, e.g. ``heatup_rate_limit_c_per_h``), bound to it."""
        import npprl  # noqa: F401  (registers the environments)

        env: gym.Env[Any, Any] = gym.make(ENV_ID, **{**self.card.env_kwargs, **overrides})
        self.bind_env(env)
        return env

    def fork(self, core: HeatupCore, index: int | None = None) -> Self:
        """This agent bound to ``core``'s plants, leaving this one as it is. With ``index``,
        they are copies of plant ``index`` of the plants this one is bound to
        (counterfactual branches): each continues its ramp from there; without, their
        ramps start with their episodes."""
        new = copy.copy(self)
        new._ramp = Ramp()
        if index is not None and len(self._ramp.time_s) > index:
            new._ramp.take(self._ramp, index, core.n)
        new._core = core
        return new

    # ------------------------------------------------------------------ acting
    def inputs(
        self, obs: Mapping[str, Any], commit: bool = False
    ) -> dict[str, NDArray[np.float32]]:
        """The batched inputs the network is given for ``obs``: the temperature goal ramped
        under the bound plants' heat-up-rate limits (rule 1); ``obs`` itself otherwise.
        Looking changes nothing: ``act`` keeps the ramp (``commit``)."""
        batch = {k: np.atleast_2d(np.asarray(obs[k], dtype=np.float32)) for k in INPUTS}
        if len(batch["observation"]) != len(batch["desired_goal"]):
            raise ValueError(
                f"{len(batch['observation'])} observations and {len(batch['desired_goal'])} goals"
            )
        expected = self.card.observation_dim
        if batch["observation"].shape[-1] != expected:
            raise ValueError(
                f"observation of size {batch['observation'].shape[-1]}: this agent was trained "
                f"on {expected} features; make its environment with make_env() "
                f"(gymnasium.make({ENV_ID!r}, "
                + ", ".join(f"{k}={v}" for k, v in self.card.env_kwargs.items())
                + "))"
            )
        fraction, core = self.card.temperature_ramp, self._core
        if fraction is None or core is None:
            return batch
        limits = core.rate_limits
        limited = ~np.isnan(limits)
        if not limited.any():  # no ramp on these plants: any observations are the network's
            return batch
        desired = batch["desired_goal"]
        if len(limits) != len(desired):
            raise ValueError(
                f"{len(desired)} observations for an agent bound to {len(limits)} plants "
                "under a heat-up-rate limit: its ramp is theirs; bind it to the environment "
                "these come from (bind_env, or make_env)"
            )
        current = mdp.denormalize_goal(batch["achieved_goal"])
        target = mdp.denormalize_goal(desired)
        step_c = rise_per_decision_c(fraction, limits)
        target[:, 2] = self._ramp.step(
            core.plant.time_s, step_c, current[:, 2], target[:, 2], commit
        )
        goal = np.where(limited[:, None], mdp.normalize_goal(target), desired)
        return {**batch, "desired_goal": goal.astype(np.float32)}

    def act(
        self, obs: Mapping[str, Any], noise: NDArray[np.float32] | None = None
    ) -> NDArray[np.float32]:
        """(n, 5) actions for a batched observation: ramp, network, interlock, command filter
        (the module docstring), with ``noise`` (n, 5) a stochastic action."""
        x = self.inputs(obs, commit=True)
        achieved, desired = x["achieved_goal"], x["desired_goal"]
        action = np.asarray(
            self.network.squashed(x["observation"], achieved, desired, noise), dtype=np.float32
        )
        if self.card.cooling_interlock:
            action = interlocked(action, achieved, desired)
        column = self.card.device_column
        if self.card.command_gain < 1.0 and column is not None:
            positions = x["observation"][:, column : column + action.shape[1]]
            action = mdp.filtered(action, positions, self.card.command_gain)
        return action

    def __call__(self, obs: dict[str, NDArray[np.float32]]) -> NDArray[np.float32]:
        return self.act(obs)

    def predict(
        self,
        observation: Mapping[str, Any],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        """SB3's ``predict``: (the action, or (n, 5) actions for a batch, None)."""
        single = np.asarray(observation["observation"]).ndim == 1
        noise = None
        if not deterministic:
            n = len(np.atleast_2d(np.asarray(observation["observation"])))
            noise = self._rng.standard_normal((n, 5)).astype(np.float32)
        out = self.act(observation, noise)
        return (out[0] if single else out), None


def core_of(env: Any) -> HeatupCore:
    """The batched core under an npprl environment (single, vector or SB3 VecEnv, wrapped)."""
    seen = env
    for _ in range(16):
        for found in (
            getattr(seen, "core", None),
            getattr(getattr(seen, "batch", None), "core", None),
        ):
            if isinstance(found, HeatupCore):
                return found
        nxt = getattr(seen, "env", None) or getattr(seen, "venv", None)
        if nxt is None:
            unwrapped = getattr(seen, "unwrapped", None)
            nxt = unwrapped if unwrapped is not seen else None
        if nxt is None:
            break
        seen = nxt
    raise TypeError(f"{type(env).__name__}: not an npprl environment (no heat-up core inside)")
