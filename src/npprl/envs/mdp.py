"""The paper's MDP: scaling of goals and features, the reward (Eqs. 10–13), and targets.

Everything here is a pure function of arrays, shared by the single and the batched
environment so that both, and HER's relabelling, compute exactly the same thing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from npprl.plant import PlantParams, pt_bounds
from npprl.plant import violation as plant_violation
from npprl.plant.capability import holding_problem
from npprl.plant.limits import LEVEL_MAX_PCT, LEVEL_MIN_PCT, Violation
from npprl.plant.plant import PRESSURE_RANGE_KGCM2, TEMPERATURE_RANGE_C

OBJECTIVES = ("pressure", "level", "temperature")
UNITS = ("kg/cm²", "%", "°C")
TARGET_KEYS = ("pressure_kgcm2", "level_pct", "temperature_c")

TOLERANCE = np.array([1.0, 2.0, 3.0])
"""Half-width of each objective's band: |target − value| < tolerance earns the reward."""
PAPER_TARGET_RANGES = ((20.0, 35.0), (20.0, 60.0), (110.0, 180.0))
"""The paper's target sampling ranges: P [kg/cm²], V [%], T [°C]."""
GOAL_CENTER = np.array([(lo + hi) / 2.0 for lo, hi in PAPER_TARGET_RANGES])
GOAL_HALF_RANGE = np.array([(hi - lo) / 2.0 for lo, hi in PAPER_TARGET_RANGES])
"""Goals are scaled so that the paper's target ranges (P 20–35 kg/cm², V 20–60%,
T 110–180 °C) map onto [−1, 1]: a tolerance band is then 0.13, 0.10 and 0.09 wide, not the
0.006–0.02 of the paper's min–max scaling (see docs/environment.md)."""
CHANGE_SCALE = np.array([1.0, 1.0, 0.5])
"""Change over the last 60 s is divided by 1 kg/cm², 1% and 0.5 °C."""
MARGIN_SCALE = 10.0
MARGIN_CLIP = 10.0
HEATUP_RATE_SCALE = 55.0

GOAL_LOW = (
    np.array([PRESSURE_RANGE_KGCM2[0], 0.0, TEMPERATURE_RANGE_C[0]]) - GOAL_CENTER
) / GOAL_HALF_RANGE
GOAL_HIGH = (
    np.array([PRESSURE_RANGE_KGCM2[1], 100.0, TEMPERATURE_RANGE_C[1]]) - GOAL_CENTER
) / GOAL_HALF_RANGE

_F = TypeVar("_F", bound=np.floating[Any])


def setpoints_from_actions(actions: NDArray[_F]) -> NDArray[_F]:
    """Actions in [−1, 1] (clipped) -> device setpoints in [0, 1]: (a + 1) / 2, in the
    actions' own precision (float32 actions give float32 setpoints)."""
    out: NDArray[_F] = (np.clip(actions, -1.0, 1.0) + 1.0) / 2.0
    return out


def actions_from_setpoints(setpoints: ArrayLike) -> NDArray[np.float32]:
    """Device setpoints in [0, 1] -> the actions in [−1, 1] that give them: 2 s − 1,
    computed in the setpoints' precision, as float32 (the action space's type)."""
    return (2.0 * np.asarray(setpoints) - 1.0).astype(np.float32)


GAIN_RANGE = (0.01, 1.0)
"""Allowed gains of the command filter (npprl.control.command; a gain of 0 would never
move a device)."""


def check_gain(gain: float, observes_devices: bool = True, name: str = "command gain") -> float:
    """``gain`` as a float in GAIN_RANGE, or a ValueError naming it (``name``) and the range. A gain
    below 1 also needs an agent that observes its device positions (``observes_devices``):
    the filter starts from them."""
    g = number_in(name, gain, *GAIN_RANGE)
    if g < 1.0 and not observes_devices:
        raise ValueError(
            f"{name} = {g} needs observe_devices = true (the filter starts from the "
            "device positions the agent observes)"
        )
    return g


def filtered(
    actions: NDArray[np.float32], positions: NDArray[np.floating[Any]], gain: float
) -> NDArray[np.float32]:
    """(n, 5) actions in [−1, 1] moved ``gain`` of the way from the (n, 5) device positions
    in [0, 1] (as actions: 2 p − 1, in the positions' precision) towards them."""
    here = actions_from_setpoints(positions)
    out: NDArray[np.float32] = (here + np.float32(gain) * (np.clip(actions, -1, 1) - here)).astype(
        np.float32
    )
    return out


FEATURES = (
    "pressure_change",
    "level_change",
    "temperature_change",
    "heatup_rate",
    "pt_lower_margin",
    "pt_upper_margin",
    "level_lower_margin",
    "level_upper_margin",
)
FEATURE_LOW = np.array(
    [
        -1000.0,
        -1000.0,
        -1000.0,
        -100.0,
        -MARGIN_CLIP,
        -MARGIN_CLIP,
        (0.0 - LEVEL_MIN_PCT) / MARGIN_SCALE,
        (LEVEL_MAX_PCT - 100.0) / MARGIN_SCALE,
    ]
)
FEATURE_HIGH = np.array(
    [
        1000.0,
        1000.0,
        1000.0,
        100.0,
        MARGIN_CLIP,
        MARGIN_CLIP,
        (100.0 - LEVEL_MIN_PCT) / MARGIN_SCALE,
        LEVEL_MAX_PCT / MARGIN_SCALE,
    ]
)

RATE_MARGIN_SCALE = 10.0
RATE_MARGIN_CLIP = 10.0
"""The heat-up-rate-limit margin: (limit − RCS rise in the last hour) / 10 °C, clipped to
±10; +10 (100 °C/h of room, more than any heat-up can use) when no limit is in force."""
RATE_MARGIN_FEATURE = "heatup_rate_margin"


def rate_limit_margin(
    limit_c_per_h: NDArray[np.float64], rise_last_hour_c: NDArray[np.float64]
) -> NDArray[np.float32]:
    """The observation feature of a heat-up-rate limit (NaN: none), (n,)."""
    margin = np.where(
        np.isnan(limit_c_per_h),
        RATE_MARGIN_CLIP,
        (limit_c_per_h - rise_last_hour_c) / RATE_MARGIN_SCALE,
    )
    return np.clip(margin, -RATE_MARGIN_CLIP, RATE_MARGIN_CLIP).astype(np.float32)


SURVIVAL_REWARD = 0.1
OBJECTIVE_REWARD = 10.0
VIOLATION_REWARD = -10.0
REWARD_TERMS = ("survival", "pressure", "level", "temperature", "constraint")

TARGET_LEVEL_RANGE_PCT = (LEVEL_MIN_PCT + TOLERANCE[1], LEVEL_MAX_PCT - TOLERANCE[1])
"""Allowed level targets [%]: the band stays inside the level limits."""
TARGET_TEMPERATURE_RANGE_C = (37.0 + TOLERANCE[2], TEMPERATURE_RANGE_C[1] - TOLERANCE[2])
"""Allowed temperature targets [°C]: the band stays inside the PT curve's table."""


def normalize_goal(values: ArrayLike) -> NDArray[np.float32]:
    """(P [kg/cm²], V [%], T [°C]) -> the goal scaling, float32, shape (..., 3)."""
    scaled = (np.asarray(values, dtype=np.float64) - GOAL_CENTER) / GOAL_HALF_RANGE
    return np.asarray(scaled, dtype=np.float32)


def denormalize_goal(goal: ArrayLike) -> NDArray[np.float64]:
    """The goal scaling -> (P [kg/cm²], V [%], T [°C]), float64, shape (..., 3)."""
    return np.asarray(np.asarray(goal, dtype=np.float64) * GOAL_HALF_RANGE + GOAL_CENTER)


def features(
    values: NDArray[np.float64],
    previous: NDArray[np.float64],
    heatup_rate_c_per_h: NDArray[np.float64],
) -> NDArray[np.float32]:
    """The goal-free observation: change over the last 60 s, heat-up rate, and the margins
    to the PT curve and the level limits. ``values`` and ``previous`` are (n, 3) raw."""
    p, v, t = values[:, 0], values[:, 1], values[:, 2]
    lower, upper = pt_bounds(t)
    out = np.empty((values.shape[0], len(FEATURES)))
    out[:, 0:3] = (values - previous) / CHANGE_SCALE
    out[:, 3] = heatup_rate_c_per_h / HEATUP_RATE_SCALE
    out[:, 4] = np.clip((p - lower) / MARGIN_SCALE, -MARGIN_CLIP, MARGIN_CLIP)
    out[:, 5] = np.clip((upper - p) / MARGIN_SCALE, -MARGIN_CLIP, MARGIN_CLIP)
    out[:, 6] = (v - LEVEL_MIN_PCT) / MARGIN_SCALE
    out[:, 7] = (LEVEL_MAX_PCT - v) / MARGIN_SCALE
    return np.clip(out, FEATURE_LOW, FEATURE_HIGH).astype(np.float32)


def assess(
    achieved_goal: ArrayLike, desired_goal: ArrayLike
) -> tuple[NDArray[np.bool_], NDArray[np.int8]]:
    """(objectives met (..., 3), violation code (...)) from goals in the goal scaling."""
    current = denormalize_goal(achieved_goal)
    target = denormalize_goal(desired_goal)
    met = np.abs(target - current) < TOLERANCE
    code = plant_violation(current[..., 0], current[..., 1], current[..., 2])
    return met, code


def reward_terms(achieved_goal: ArrayLike, desired_goal: ArrayLike) -> NDArray[np.float64]:
    """The five terms of Eq. 10 per transition, shape (..., 5), in REWARD_TERMS order."""
    return terms_of(*assess(achieved_goal, desired_goal))


def terms_of(met: NDArray[np.bool_], code: NDArray[np.int8]) -> NDArray[np.float64]:
    """Reward terms from an ``assess`` result."""
    terms = np.empty((*met.shape[:-1], len(REWARD_TERMS)))
    terms[..., 0] = SURVIVAL_REWARD
    terms[..., 1:4] = met * OBJECTIVE_REWARD
    terms[..., 4] = np.where(code != Violation.NONE, VIOLATION_REWARD, 0.0)
    return terms


def compute_reward(
    achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any = None
) -> NDArray[np.float64]:
    """Eq. 10: 0.1 + 10 per objective within its band − 10 on a violation, the violation
    derived from the achieved (P, V, T). Vectorised. ``info`` (one info dict or an array of
    them, as HER passes) is read for what depends on the transition rather than on the goal:
    the heat-up-rate violation (a transition whose info says ``violation == "heatup_rate"``
    keeps its −10 under any relabelled goal) and, under the operator reward, the
    ``device_cost`` it paid."""
    met, code = assess(achieved_goal, desired_goal)
    if info is not None:
        code = np.where(code == Violation.NONE, heatup_codes(info, code.shape), code)
    total: NDArray[np.float64] = terms_of(met, code).sum(axis=-1)
    if info is not None:
        total = total - info_costs(info, total.shape)
    return total


REWARDS = ("paper", "operator")
TRAVEL_COST = 2.0
"""Operator reward: cost per stroke of setpoint change, summed over the five devices (a
full stroke of one valve costs 2, a fifth of a step's best reward of 30.1)."""
REVERSAL_COST = 0.5
"""Operator reward: cost per device whose setpoint turns back (opened, then closed)."""
MOVE_DEADBAND = 1e-3
"""Setpoint changes smaller than this [stroke] count as no move for the reversals."""


def device_cost(
    move: NDArray[np.float64], last_move: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(cost per env, each device's last nonzero move after this one) for setpoint changes
    ``move`` (n, 5): TRAVEL_COST per stroke and REVERSAL_COST per device that reverses."""
    moving = np.abs(move) > MOVE_DEADBAND
    reversed_ = moving & (move * last_move < 0.0)
    cost = TRAVEL_COST * np.abs(move).sum(axis=1) + REVERSAL_COST * reversed_.sum(axis=1)
    return cost, np.where(moving, move, last_move)


HEATER, SPRAY = 2, 4
"""The heater's and the spray's columns among the five devices."""


def heat_spray_overlap(setpoints: NDArray[np.float64]) -> NDArray[np.float64]:
    """The lesser of the heater and spray setpoints (n, 5) -> (n,): heat put into the PZR
    and taken out of it by the spray at once, which only a fight between them needs."""
    return np.minimum(setpoints[..., HEATER], setpoints[..., SPRAY])


def _per_info(values: list[Any], shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
    """``values`` (one per info dict) in ``shape``: one info for all, or one per transition."""
    out = np.array(values, dtype=dtype)
    if out.size not in (1, int(np.prod(shape))):
        raise ValueError(f"{out.size} info dicts for {int(np.prod(shape))} transitions")
    return np.full(shape, out[0], dtype=dtype) if out.size == 1 else out.reshape(shape)


def _infos(info: Any) -> NDArray[Any]:
    return np.asarray(info, dtype=object).reshape(-1)


def info_costs(info: Any, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """The ``device_cost`` each info dict records (0 where none), in ``shape``."""
    costs = [float(i.get("device_cost", 0.0)) if isinstance(i, dict) else 0.0 for i in _infos(info)]
    return _per_info(costs, shape, np.float64)


HEATUP_RATE_LABEL = Violation.HEATUP_RATE.label


def heatup_codes(info: Any, shape: tuple[int, ...]) -> NDArray[np.int8]:
    """Violation code HEATUP_RATE where an info dict says so, else NONE, in ``shape``."""
    flags = [isinstance(i, dict) and i.get("violation") == HEATUP_RATE_LABEL for i in _infos(info)]
    codes = [Violation.HEATUP_RATE if f else Violation.NONE for f in flags]
    return _per_info(codes, shape, np.int8)


def number_in(name: str, value: Any, lo: float, hi: float) -> float:
    """``value`` as a float if it is a finite number in [lo, hi]; else a ValueError naming
    ``name``, the value and the allowed range."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} = {value!r} is not a number; allowed range is [{lo}, {hi}]")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name} = {value}: allowed range is [{lo}, {hi}]")
    return float(value)


# ------------------------------------------------------------------------------- targets
def target_problem(
    pressure_kgcm2: float,
    level_pct: float,
    temperature_c: float,
    params: PlantParams | None = None,
) -> str | None:
    """Why a target cannot be held inside the limits with its tolerance band, or None.

    Allowed: level in [17 + 2, 99 − 2]%; the band P ± 1 kg/cm² inside the PT curve at every
    temperature of the band T ± 3 °C; temperature inside the PT curve's range; and, given the
    plant's parameters, a temperature the plant can hold (its RHR, charging/letdown and
    losses at their cooling limit out-remove the RCP and decay heat:
    ``npprl.plant.capability``)."""
    values = (pressure_kgcm2, level_pct, temperature_c)
    for key, value in zip(TARGET_KEYS, values, strict=True):
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
            return f"{key} = {value!r} is not a number"
        if not np.isfinite(value):
            return f"{key} = {value} is not finite"
    lo_v, hi_v = TARGET_LEVEL_RANGE_PCT
    if not lo_v <= level_pct <= hi_v:
        return f"level_pct = {level_pct}: allowed range is [{lo_v}, {hi_v}] %"
    lo_t, hi_t = TARGET_TEMPERATURE_RANGE_C
    if not lo_t <= temperature_c <= hi_t:
        return f"temperature_c = {temperature_c}: allowed range is [{lo_t}, {hi_t}] °C"
    lo_p, hi_p = pressure_range_at(temperature_c)
    if not lo_p <= pressure_kgcm2 <= hi_p:
        return (
            f"pressure_kgcm2 = {pressure_kgcm2} at {temperature_c} °C: allowed range is "
            f"[{lo_p:.2f}, {hi_p:.2f}] kg/cm² (PT curve with the tolerance bands)"
        )
    if params is not None:
        return holding_problem(params, pressure_kgcm2, temperature_c, float(TOLERANCE[2]))
    return None


def pressure_range_at(temperature_c: float) -> tuple[float, float]:
    """Allowed target pressures [kg/cm²] at a target temperature: the PT curve over the band
    T ± 3 °C, narrowed by the 1 kg/cm² band."""
    band = np.linspace(temperature_c - TOLERANCE[2], temperature_c + TOLERANCE[2], 61)
    lower, upper = pt_bounds(band)
    return float(lower.max() + TOLERANCE[0]), float(
        min(upper.min(), PRESSURE_RANGE_KGCM2[1]) - TOLERANCE[0]
    )


@dataclass(frozen=True)
class TargetSampler:
    """Uniform targets over ranges, redrawn until they can be held (``target_problem``).
    The default is the paper's ranges."""

    pressure_kgcm2: tuple[float, float] = PAPER_TARGET_RANGES[0]
    level_pct: tuple[float, float] = PAPER_TARGET_RANGES[1]
    temperature_c: tuple[float, float] = PAPER_TARGET_RANGES[2]

    def __post_init__(self) -> None:
        for key in TARGET_KEYS:
            lo, hi = getattr(self, key)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise ValueError(f"target range {key} = {(lo, hi)}: need finite lo <= hi")
        rng = np.random.default_rng(0)
        if not any(target_problem(*self._draw(rng)) is None for _ in range(1000)):
            raise ValueError(f"no target in {self} can be held inside the limits")

    def _draw(self, rng: np.random.Generator) -> tuple[float, float, float]:
        p = float(rng.uniform(*self.pressure_kgcm2))
        v = float(rng.uniform(*self.level_pct))
        t = float(rng.uniform(*self.temperature_c))
        return p, v, t

    def sample(
        self, rng: np.random.Generator, params: PlantParams | None = None
    ) -> dict[str, float]:
        """One target; with ``params``, only targets that plant can hold."""
        while True:
            p, v, t = self._draw(rng)
            if target_problem(p, v, t, params) is None:
                return dict(zip(TARGET_KEYS, (p, v, t), strict=True))


def paper_features(observation: dict[str, NDArray[Any]]) -> dict[str, NDArray[np.float64]]:
    """The paper's 12 state features in its units, from an observation (single or batched):
    current, change over the last 60 s, deviation (target − current) and target, each for
    (P, V, T)."""
    current = denormalize_goal(observation["achieved_goal"])
    target = denormalize_goal(observation["desired_goal"])
    change = np.asarray(observation["observation"], dtype=np.float64)[..., 0:3] * CHANGE_SCALE
    return {"current": current, "change": change, "deviation": target - current, "target": target}
