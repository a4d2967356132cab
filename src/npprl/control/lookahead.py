"""Lookahead: what the plant would do under candidate setpoint sequences.

From a live ``Plant`` the engine clones, for each of M live plants, K plants in one batch of
M x K, runs each clone through its own move-blocked setpoint sequence (blocks of setpoints,
each held for a given number of seconds) and returns the predicted trajectory, the time to
each limit and, with ``score``, a cost. The live plant is only read (``Plant.get_state``),
never stepped or changed; a clone is the live plant's exact state (PZR regions, device
positions, the hour of temperature history behind the heat-up rate, the substeps setting),
so with the live plant's own parameters a prediction equals, bit for bit, what the live
plant does under the same setpoints.

>>> from npprl.control.lookahead import Lookahead, Limits
>>> engine = Lookahead()
>>> plan = np.tile([0.5, 0.5, 0.5, 0.5, 0.0], (8, 3, 1))    # K = 8 candidates, 3 blocks
>>> pred = engine.predict(plant, plan, block_s=(300, 600, 900), indices=[0])
>>> pred.pressure_kgcm2.shape                                # (M, K, samples): (1, 8, 30)
>>> pred.time_to_violation_s                                 # (1, 8), inf where none

Violations are checked on the samples (every ``sample_s`` seconds, 60 by default: the
moments at which the environment checks them), in the environment's order of precedence.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from npprl.envs import mdp
from npprl.plant import DEVICES, Plant, PlantParams, pt_bounds
from npprl.plant.limits import LEVEL_MAX_PCT, LEVEL_MIN_PCT

LIMITS: tuple[str, ...] = (
    "level_low",
    "level_high",
    "pt_low",
    "pt_high",
    "heatup_rate",
    "model_validity",
)
"""The limits a prediction checks, in the order of precedence when several are crossed at
the same sample (the first four as ``npprl.plant.Violation``)."""
LEVEL_LOW, LEVEL_HIGH, PT_LOW, PT_HIGH, HEATUP_RATE, MODEL_VALIDITY = range(len(LIMITS))
MARGIN_UNITS: tuple[str, ...] = ("%", "%", "kg/cm²", "kg/cm²", "°C/h", "-")


@dataclass(frozen=True)
class Limits:
    """The limits a prediction is checked against, optionally tightened by margins.

    A limit counts as crossed at a sample where its margin is below the margin given here
    (0 by default: exactly the environment's violations). ``heatup_rate_limit_c_per_h``
    None: no heat-up-rate limit (the environment default; the tech-spec suite sets 28 °C/h).
    The limit is on the rise of the RCS temperature over the last hour, as the environment
    checks it.
    """

    level_min_pct: float = LEVEL_MIN_PCT
    level_max_pct: float = LEVEL_MAX_PCT
    heatup_rate_limit_c_per_h: float | None = None
    level_margin_pct: float = 0.0
    """Required distance from 17% and 99% [%]."""
    pt_margin_kgcm2: float = 0.0
    """Required distance from both PT bounds [kg/cm²]."""
    heatup_rate_margin_c_per_h: float = 0.0
    """Required distance below the heat-up-rate limit [°C/h]."""

    def __post_init__(self) -> None:
        for name in ("level_margin_pct", "pt_margin_kgcm2", "heatup_rate_margin_c_per_h"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"Limits.{name} = {value}: must be a finite number >= 0")
        if not self.level_min_pct < self.level_max_pct:
            raise ValueError(
                f"Limits: level_min_pct = {self.level_min_pct} must be below "
                f"level_max_pct = {self.level_max_pct}"
            )
        rate = self.heatup_rate_limit_c_per_h
        if rate is not None and not (np.isfinite(rate) and rate > 0.0):
            raise ValueError(f"Limits.heatup_rate_limit_c_per_h = {rate}: must be > 0 or None")

    @property
    def required(self) -> NDArray[np.float64]:
        """The margin each limit needs, in LIMITS order (model validity: 0)."""
        return np.array(
            [
                self.level_margin_pct,
                self.level_margin_pct,
                self.pt_margin_kgcm2,
                self.pt_margin_kgcm2,
                self.heatup_rate_margin_c_per_h,
                0.0,
            ]
        )


def margins(
    pressure_kgcm2: ArrayLike,
    level_pct: ArrayLike,
    temperature_c: ArrayLike,
    rise_last_hour_c: ArrayLike,
    valid: ArrayLike,
    limits: Limits | None = None,
) -> NDArray[np.float64]:
    """Distance to each limit (LIMITS order, last axis), positive inside: level above the
    minimum and below the maximum [%], pressure above the lower and below the upper PT bound
    at the temperature [kg/cm²], the rise of the last hour below the heat-up-rate limit [°C
    in an hour] (inf without one), and model validity (1 while valid, −1 once not)."""
    limits = limits or Limits()
    p = np.asarray(pressure_kgcm2, dtype=np.float64)
    v = np.asarray(level_pct, dtype=np.float64)
    lower, upper = pt_bounds(temperature_c)
    rate = np.asarray(rise_last_hour_c, dtype=np.float64)
    limit = np.inf if limits.heatup_rate_limit_c_per_h is None else limits.heatup_rate_limit_c_per_h
    return np.stack(
        [
            v - limits.level_min_pct,
            limits.level_max_pct - v,
            p - lower,
            upper - p,
            limit - rate,
            np.where(np.asarray(valid, dtype=bool), 1.0, -1.0),
        ],
        axis=-1,
    )


@dataclass(frozen=True)
class Prediction:
    """Predicted trajectories of M live plants x K candidates, sampled every ``sample_s``.

    Arrays have leading axes (M, K); samples are taken after ``time_s`` seconds (the first
    ``sample_s`` after now, the last at the horizon)."""

    time_s: NDArray[np.float64]
    """(S,) seconds after now of each sample."""
    pressure_kgcm2: NDArray[np.float64]
    """(M, K, S) PZR pressure [kg/cm²]."""
    level_pct: NDArray[np.float64]
    """(M, K, S) PZR level [%]."""
    temperature_c: NDArray[np.float64]
    """(M, K, S) RCS average temperature [°C]."""
    rise_last_hour_c: NDArray[np.float64]
    """(M, K, S) RCS temperature less its value one hour before [°C]: the environment's
    heat-up-rate measure (``Plant.temperature_rise_last_hour_c``), the live plant's history
    before now included."""
    devices: NDArray[np.float64]
    """(M, K, S, 5) actual device positions."""
    setpoints: NDArray[np.float64]
    """(M, K, S, 5) the setpoints held during the interval ending at each sample (after
    clipping to [0, 1]; the recovery policy's where it ran)."""
    valid: NDArray[np.bool_]
    """(M, K, S) inside the model's validity (a clone that leaves it is frozen)."""
    margin: NDArray[np.float64]
    """(M, K, S, len(LIMITS)) distance to each limit, see ``margins``."""
    limits: Limits = field(default_factory=Limits)

    @property
    def time_to_s(self) -> NDArray[np.float64]:
        """(M, K, len(LIMITS)) seconds from now to the first sample at which each limit is
        crossed (its margin below ``limits.required``); inf where it is not."""
        crossed = self.margin < self.limits.required
        first = np.argmax(crossed, axis=2)
        t = self.time_s[first]
        return np.where(crossed.any(axis=2), t, np.inf)

    @property
    def time_to_violation_s(self) -> NDArray[np.float64]:
        """(M, K) seconds to the first crossing of any limit; inf where none."""
        out: NDArray[np.float64] = self.time_to_s.min(axis=2)
        return out

    @property
    def violation(self) -> NDArray[np.int64]:
        """(M, K) index into LIMITS of the first limit crossed (ties: LIMITS order), −1 for
        none."""
        tt = self.time_to_s
        first = tt.min(axis=2, keepdims=True)
        idx = np.argmax(tt == first, axis=2)
        return np.where(np.isfinite(first[..., 0]), idx, -1)

    @property
    def violates(self) -> NDArray[np.bool_]:
        """(M, K) whether any limit is crossed within the horizon."""
        return np.asarray(np.isfinite(self.time_to_violation_s))

    @property
    def min_margin(self) -> NDArray[np.float64]:
        """(M, K, len(LIMITS)) smallest margin to each limit over the horizon."""
        out: NDArray[np.float64] = self.margin.min(axis=2)
        return out

    def violation_labels(self) -> list[list[str | None]]:
        """The first limit crossed by name (None for none), as an M x K nested list."""
        return [[None if j < 0 else LIMITS[j] for j in row] for row in self.violation.tolist()]


def block_schedule(block_s: Sequence[int], sample_s: int) -> NDArray[np.int64]:
    """Which block each sample falls in; checks that blocks are multiples of ``sample_s``."""
    if isinstance(sample_s, bool) or not isinstance(sample_s, int | np.integer) or sample_s < 1:
        raise ValueError(f"sample_s = {sample_s!r}: must be an integer >= 1")
    if len(block_s) == 0:
        raise ValueError("block_s is empty: need at least one block duration [s]")
    out = []
    for b, d in enumerate(block_s):
        if isinstance(d, bool) or not isinstance(d, int | np.integer) or d < 1:
            raise ValueError(f"block_s[{b}] = {d!r}: must be an integer number of seconds >= 1")
        if d % sample_s:
            raise ValueError(f"block_s[{b}] = {d} s is not a multiple of sample_s = {sample_s} s")
        out += [b] * (int(d) // sample_s)
    return np.array(out, dtype=np.int64)


def with_models(
    setpoints: ArrayLike, models: Sequence[PlantParams]
) -> tuple[NDArray[np.float64], list[PlantParams]]:
    """Every candidate under every model: (M, C, B, 5) setpoints and E models become
    (M, C x E, B, 5) setpoints and the C x E per-candidate parameters for ``predict``
    (candidate c under model e at index c x E + e; reshape results to (M, C, E, ...))."""
    sp = np.asarray(setpoints, dtype=np.float64)
    models = list(models)
    if sp.ndim != 4 or not models:
        raise ValueError(f"setpoints of shape {sp.shape}: need (M, C, B, 5) and >= 1 model")
    return np.repeat(sp, len(models), axis=1), models * sp.shape[1]


Recovery = Callable[[Plant, int], ArrayLike]
"""A feedback policy run on the clones after the blocks: (clones, interval) -> setpoints."""
Feedback = Callable[[Plant, int, NDArray[np.float64]], ArrayLike]
"""A law applied within the blocks: (clones, sample interval, planned (N, 5)) -> setpoints."""


class Lookahead:
    """The lookahead engine. Keeps the clone batch between calls (same size and parameters:
    no re-allocation), so a controller calling it every decision pays only the simulation.
    Stateless otherwise: the same inputs give the same prediction, bit for bit."""

    def __init__(self) -> None:
        self._clone: Plant | None = None
        self._clone_params: list[PlantParams] = []

    def predict(
        self,
        plant: Plant,
        setpoints: ArrayLike,
        block_s: Sequence[int],
        indices: ArrayLike | None = None,
        params: PlantParams | Sequence[PlantParams] | None = None,
        limits: Limits | None = None,
        sample_s: int = 60,
        recovery: Recovery | None = None,
        recovery_s: int = 0,
        feedback: Feedback | None = None,
    ) -> Prediction:
        """Predict K candidate setpoint sequences for each of M live plants.

        Parameters
        ----------
        plant:
            The live batch; only read.
        setpoints:
            (M, K, B, 5) or, for one live plant, (K, B, 5) setpoints in [0, 1] (DEVICES
            order): block b is held for ``block_s[b]`` seconds.
        block_s:
            Duration of each block [s]; each a multiple of ``sample_s``. Horizon: their sum.
        indices:
            The M live plants (default: all of them, in order).
        params:
            The clones' model: None for each live plant's own parameters (an exact twin),
            one ``PlantParams`` for every clone (e.g. the nominal ``PlantParams()``), a
            sequence of K, one per candidate (see ``with_models`` for ensembles), or of
            M x K, one per clone (row i x K + k: candidate k of live plant i).
        limits:
            What counts as crossing a limit (``Prediction.time_to_s``); default ``Limits()``.
        sample_s:
            Seconds between samples of the trajectory [s].
        recovery, recovery_s:
            Optionally, a feedback policy that takes over after the blocks for
            ``recovery_s`` more seconds (a multiple of ``sample_s``): called before each
            sample interval as ``recovery(clones, j)`` with the clone batch (M x K plants,
            row i x K + k is candidate k of live plant i; read it, do not step it) and the
            number j of the interval since it took over; returns (M x K, 5) setpoints.
        feedback:
            Optionally, a law applied during the blocks: before each sample interval s,
            ``feedback(clones, s, planned)`` turns the block's planned (M x K, 5) values into
            the setpoints held (e.g. a bias plus a correction from the clone's state, as a
            controller with inner loops will apply them).
        """
        limits = limits or Limits()
        idx = np.arange(plant.n) if indices is None else np.atleast_1d(np.asarray(indices))
        idx = idx.astype(np.intp)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= plant.n:
            raise ValueError(f"indices {idx.tolist()}: need plants in [0, {plant.n - 1}]")
        sp = np.asarray(setpoints, dtype=np.float64)
        if sp.ndim == 3 and idx.size == 1:
            sp = sp[None]
        m = idx.size
        if sp.ndim != 4 or sp.shape[0] != m or sp.shape[3] != len(DEVICES):
            raise ValueError(
                f"setpoints of shape {sp.shape}: expected ({m}, K, B, {len(DEVICES)}) "
                f"for {m} live plant(s), or (K, B, 5) for one"
            )
        k, n_blocks = sp.shape[1], sp.shape[2]
        if n_blocks != len(block_s):
            raise ValueError(f"setpoints have {n_blocks} blocks but block_s has {len(block_s)}")
        if not np.isfinite(sp).all():
            raise ValueError("setpoints must be finite numbers in [0, 1]")
        which = block_schedule(block_s, sample_s)
        if recovery_s:
            if recovery is None or recovery_s < 0 or recovery_s % sample_s:
                raise ValueError(
                    f"recovery_s = {recovery_s}: needs a recovery policy and a multiple of "
                    f"sample_s = {sample_s} s"
                )
            which = np.concatenate([which, np.full(recovery_s // sample_s, -1)])
        clone = self._clone_for(plant, idx, k, params)
        clone.set_state(plant.get_state().tiled(idx, k))

        n = m * k
        flat = sp.reshape(n, n_blocks, len(DEVICES))
        samples = which.size
        p = np.empty((n, samples))
        v = np.empty((n, samples))
        t = np.empty((n, samples))
        rate = np.empty((n, samples))
        dev = np.empty((n, samples, len(DEVICES)))
        valid = np.empty((n, samples), dtype=bool)
        applied = np.empty((n, samples, len(DEVICES)))
        j = 0
        for s, b in enumerate(which.tolist()):
            if b >= 0:
                planned = flat[:, b]
                if feedback is not None:
                    planned = np.asarray(feedback(clone, s, planned), dtype=np.float64)
                    if planned.shape != (n, len(DEVICES)):
                        raise ValueError(
                            f"feedback returned setpoints of shape {planned.shape}: "
                            f"expected ({n}, 5)"
                        )
                clone.step(planned, seconds=sample_s)
            else:
                assert recovery is not None
                sp_r = np.asarray(recovery(clone, j), dtype=np.float64)
                if sp_r.shape != (n, len(DEVICES)):
                    raise ValueError(
                        f"recovery returned setpoints of shape {sp_r.shape}: expected ({n}, 5)"
                    )
                clone.step(sp_r, seconds=sample_s)
                j += 1
            applied[:, s] = clone.setpoints
            p[:, s] = clone.pressure_kgcm2
            v[:, s] = clone.level_pct
            t[:, s] = clone.temperature_c
            rate[:, s] = clone.temperature_rise_last_hour_c
            dev[:, s] = clone.devices
            valid[:, s] = clone.valid
        shape = (m, k, samples)
        return Prediction(
            time_s=sample_s * np.arange(1, samples + 1, dtype=np.float64),
            pressure_kgcm2=p.reshape(shape),
            level_pct=v.reshape(shape),
            temperature_c=t.reshape(shape),
            rise_last_hour_c=rate.reshape(shape),
            devices=dev.reshape((*shape, len(DEVICES))),
            setpoints=applied.reshape((*shape, len(DEVICES))),
            valid=valid.reshape(shape),
            margin=margins(p, v, t, rate, valid, limits).reshape((*shape, len(LIMITS))),
            limits=limits,
        )

    def _clone_for(
        self,
        plant: Plant,
        idx: NDArray[np.intp],
        k: int,
        params: PlantParams | Sequence[PlantParams] | None,
    ) -> Plant:
        if params is None:
            live = plant.params
            plist = [live[i] for i in idx.tolist() for _ in range(k)]
        elif isinstance(params, PlantParams):
            plist = [params] * (idx.size * k)
        else:
            per = list(params)
            if len(per) not in (k, k * idx.size) or not all(
                isinstance(x, PlantParams) for x in per
            ):
                raise ValueError(
                    f"params: need one PlantParams per candidate ({k}) or per clone "
                    f"({k * idx.size}), got {len(per)} items"
                )
            plist = per * idx.size if len(per) == k else per
        c = self._clone
        if c is None or c.n != len(plist) or c.substeps != plant.substeps:
            c = Plant(len(plist), params=plist, substeps=plant.substeps)
        elif self._clone_params != plist:
            c.set_params(plist)
        self._clone, self._clone_params = c, plist
        return c


def predict(
    plant: Plant,
    setpoints: ArrayLike,
    block_s: Sequence[int],
    indices: ArrayLike | None = None,
    params: PlantParams | Sequence[PlantParams] | None = None,
    limits: Limits | None = None,
    sample_s: int = 60,
    recovery: Recovery | None = None,
    recovery_s: int = 0,
    feedback: Feedback | None = None,
) -> Prediction:
    """``Lookahead().predict(...)`` in one call (allocates the clone batch each time)."""
    return Lookahead().predict(
        plant, setpoints, block_s, indices, params, limits, sample_s, recovery, recovery_s, feedback
    )


# ------------------------------------------------------------------------------ costs
@dataclass(frozen=True)
class CostWeights:
    """Weights of the trajectory cost (``score``); every term is dimensionless.

    Objective terms use the distance to each tolerance band in units of its half-width
    (P ±1 kg/cm², V ±2%, T ±3 °C, ``npprl.envs.mdp.TOLERANCE``)."""

    objective: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Per sample and objective (P, V, T): weight of the distance outside the aim band."""
    aim: float = 0.5
    """Aim band as a fraction of the tolerance band (0.5: inside half the band costs 0)."""
    edge: float = 0.0
    """Per sample and objective outside its whole tolerance band (where success is
    counted): a step on top of the linear distance, so that a plan keeps a met value in its
    band rather than trade it for margin or travel."""
    terminal: float = 10.0
    """Extra weight of the distance at the horizon's end (as ``objective``)."""
    margin: float = 5.0
    """Per sample: weight of ((wanted − margin) / wanted)² where a margin is short."""
    wanted_margin: tuple[float, float, float] = (3.0, 1.5, 5.0)
    """Margins below which the margin cost starts: level [%], PT [kg/cm²], rate [°C/h]."""
    travel: float = 20.0
    """Per stroke of setpoint change (sum over devices, between consecutive blocks and from
    the setpoints now to the first block)."""
    violation: float = 1e4
    """For a candidate that crosses a limit, plus the same again times the share of the
    horizon still ahead when it does (earlier is worse)."""


class Score(NamedTuple):
    total: NDArray[np.float64]
    """(M, K) cost of each candidate."""
    terms: dict[str, NDArray[np.float64]]
    """(M, K) per term: objective, terminal, margin, travel, violation."""


def score(
    prediction: Prediction,
    targets: ArrayLike,
    current_setpoints: ArrayLike,
    weights: CostWeights | None = None,
) -> Score:
    """The cost of each candidate: distance to each band (every sample and, weighted
    again, at the end), shortfall of margin to every limit, setpoint travel, violations.

    ``targets`` (M, 3) in (kg/cm², %, °C); ``current_setpoints`` (M, 5) what the live
    plants hold now (travel counts from them through every setpoint the prediction held)."""
    weights = weights or CostWeights()
    pred = prediction
    m, k, _ = pred.pressure_kgcm2.shape
    tgt = np.asarray(targets, dtype=np.float64).reshape(m, 1, 1, 3)
    values = np.stack([pred.pressure_kgcm2, pred.level_pct, pred.temperature_c], axis=-1)
    distance = np.abs(values - tgt) / mdp.TOLERANCE
    outside = np.maximum(distance - weights.aim, 0.0) + weights.edge * (distance > 1.0)
    outside = outside * np.asarray(weights.objective)
    objective = outside.sum(axis=(2, 3))
    terminal = weights.terminal * outside[:, :, -1].sum(axis=-1)

    wanted = np.array(
        [
            weights.wanted_margin[0],
            weights.wanted_margin[0],
            weights.wanted_margin[1],
            weights.wanted_margin[1],
            weights.wanted_margin[2],
        ]
    )
    short = np.clip((wanted - pred.margin[..., : HEATUP_RATE + 1]) / wanted, 0.0, None)
    margin = weights.margin * (np.minimum(short, 2.0) ** 2).sum(axis=(2, 3))

    now = np.asarray(current_setpoints, dtype=np.float64).reshape(m, 1, 1, len(DEVICES))
    held = np.concatenate([np.broadcast_to(now, (m, k, 1, len(DEVICES))), pred.setpoints], 2)
    steps = np.diff(held, axis=2)
    travel = weights.travel * np.abs(steps).sum(axis=(2, 3))

    horizon = float(pred.time_s[-1])
    tv = pred.time_to_violation_s
    violation = np.where(
        np.isfinite(tv), weights.violation * (2.0 - np.minimum(tv, horizon) / horizon), 0.0
    )
    terms = {
        "objective": objective,
        "terminal": terminal,
        "margin": margin,
        "travel": travel,
        "violation": violation,
    }
    total = objective + terminal + margin + travel + violation
    return Score(total, terms)
