"""The numerical kernel: advances a batch of plants in 1-s plant steps (Numba, no Python loop).

State per plant is one row of a float64 matrix (columns ``S_*``). Energy and mass are carried
in conserved form: every transfer between regions is computed once and added to one region
and subtracted from the other, so that mass and energy close to rounding error.

Scheme of one sub-step of length dt, all flows from the state at its start (pressure p):

1. RCS node. Charging, letdown, spray and the heat terms change its mass and internal energy;
   the volume is fixed, so the new temperature T' solves
   ``M(T') u(T') + C_metal T' = U* - surge_energy(M* - M(T'))`` (Newton), and the surge flow
   is what the fixed volume leaves over: ``M* - V_rcs / v(T')``.
2. Surge region: insurge enters at the RCS enthalpy, outsurge drains it first (then the upper
   liquid), and it mixes into the upper liquid with the time constant tau_mix. Enthalpy form at
   the constant pressure of the sub-step, so its boundary work is accounted exactly.
3. Saturated zone (upper liquid + vapor) receives mixing, spray, heater, losses and the
   boundary work of the surge region. Spray, wall and interface condensation move vapor mass to
   the liquid explicitly. The pressure is then solved, not integrated:

   * subcooled liquid: the vapor alone fills what the liquids leave, ``M_g v_g(p') = V_g``;
   * otherwise (liquid at or above saturation): vapor and liquid are in equilibrium, and p'
     is the pressure at which the zone's mass and internal energy fill its volume.

   Both are algebraic, so fast flashing and spray condensation cannot make the step unstable,
   even with the 3.7 m³ steam space of the 90%-level snapshot.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
from pathlib import Path

import numpy as np
from numba import njit
from numpy.typing import NDArray

from npprl.plant import params as pp
from npprl.plant.water import (
    G_P0,
    G_PINV,
    G_PN,
    SAT_T,
    SAT_UG,
    SAT_VG,
    liquid_temperature_from_h,
    liquid_temperature_from_u,
    liquid_u_v,
    lookup,
    pressure_from_vg,
    saturation_at,
)

_SOURCES = ("kernel.py", "water.py", "params.py")
_STAMP = "npprl-kernel-sources.sha256"


def drop_stale_cache(directory: Path | None = None) -> bool:
    """Numba judges a cached kernel by its own source file's timestamp, but the kernel also
    compiles in params.py's column numbers and water.py's inlined functions: after a change
    to either, the cache would run the old code without a word. Keep a digest of the three
    sources next to the cache and, when it differs, delete the cache files numba wrote for
    this package's kernel and water modules (nothing else). True if any were deleted."""
    here = Path(__file__).parent
    cache = directory or here / "__pycache__"
    digest = hashlib.sha256(b"".join((here / f).read_bytes() for f in _SOURCES)).hexdigest()
    stamp = cache / _STAMP
    with contextlib.suppress(OSError):
        if stamp.read_text() == digest:
            return False
    dropped = False
    for path in [*cache.glob("kernel.*.nb[ic]"), *cache.glob("water.*.nb[ic]")]:
        with contextlib.suppress(OSError):
            path.unlink()
            dropped = True
    with contextlib.suppress(OSError):
        cache.mkdir(exist_ok=True)
        tmp = cache / f"{_STAMP}.{os.getpid()}.tmp"
        tmp.write_text(digest)
        tmp.replace(stamp)
    return dropped


drop_stale_cache()

# State columns.
(
    S_TR,  # RCS temperature [°C]
    S_TS,  # surge-region temperature [°C]
    S_MS,  # surge-region mass [kg]
    S_TU,  # upper-liquid temperature [°C]
    S_MU,  # upper-liquid mass [kg]
    S_MG,  # vapor mass [kg]
    S_P,  # pressure [Pa]
    S_XCH,  # device positions [0, 1] (DEVICE order)
    S_XLD,
    S_XHT,
    S_XHX,
    S_XSP,
    S_TIME,  # plant time since reset [s]
    S_MIN,  # cumulative mass in through charging [kg]
    S_MOUT,  # cumulative mass out through letdown [kg]
    S_EIN,  # cumulative energy in: charging enthalpy, RCP, decay heat, heaters [J]
    S_EOUT,  # cumulative energy out: letdown enthalpy, RHR Hx, losses [J]
    S_VALID,  # 1.0 while inside the model's validity, 0.0 once frozen
    S_REASON,  # why it left (INVALID_* code)
    S_DP,  # pressure change over the last sub-step [Pa] (starting guess of the next solve)
) = range(20)
N_STATE = 20
N_DEVICES = 5
HISTORY_LEN = 61  # one RCS temperature sample per minute, an hour back

INVALID_NONE = 0
INVALID_PZR_SOLID = 1
INVALID_PZR_EMPTY = 2
INVALID_PRESSURE = 3
INVALID_TEMPERATURE = 4
INVALID_SOLVER = 5

P_VALID_MIN_PA = 1.0 * pp.KGCM2_TO_PA
P_VALID_MAX_PA = 100.0 * pp.KGCM2_TO_PA
T_VALID_MIN_C = 10.0
T_VALID_MAX_C = 330.0
STEAM_MIN_FRACTION = 0.002  # PZR counts as solid below this steam volume fraction
LIQUID_MIN_FRACTION = 0.005  # and as empty below this liquid volume fraction
_TINY_MASS = 1e-9


@njit(cache=True, inline="always")
def heater_power(xht: float, par: NDArray[np.float64]) -> float:
    """PZR heater power [W] at heater demand ``xht`` in [0, 1].

    Staged (the default, as the master pressure controller runs them): the backup banks
    are energised behind the proportional bank as the demand rises, so the delivered power
    follows the demand from 0 to the full capacity (bank on/off cycling averaged over the
    decision). Not staged (v0.1): the backup banks are always on and the demand modulates
    the proportional bank only."""
    q: float
    if par[pp.K_STAGED] != 0.0:
        q = xht * (par[pp.K_QPROP] + par[pp.K_QBACKUP])
    else:
        q = xht * par[pp.K_QPROP] + par[pp.K_QBACKUP]
    return q


@njit(cache=True)
def _move_devices(
    row: NDArray[np.float64], sp: NDArray[np.float64], par: NDArray[np.float64]
) -> None:
    """One second of device motion. Charging and letdown: the paper's toggle controllers;
    heater, RHR Hx and spray: follow the setpoint (optionally rate limited)."""
    step = par[pp.K_VSTEP]
    for j in range(2):
        x = row[S_XCH + j]
        d = sp[j] - x
        if d >= step:
            x = min(x + step, 1.0)
        elif -d >= step:
            x = max(x - step, 0.0)
        row[S_XCH + j] = x
    rate = par[pp.K_RATE]
    for j in range(2, N_DEVICES):
        x = row[S_XCH + j]
        d = sp[j] - x
        if d > rate:
            d = rate
        elif d < -rate:
            d = -rate
        row[S_XCH + j] = x + d


@njit(cache=True)
def _equilibrium_residual(
    sat: NDArray[np.float64],
    liq: NDArray[np.float64],
    g: NDArray[np.float64],
    mz: float,
    uz: float,
    vz: float,
    p: float,
) -> float:
    """Internal energy [J] that mz [kg] in equilibrium at p [Pa] in vz [m³] holds, less uz.
    Increasing in p."""
    _, vf, uf, vg, ug = saturation_at(sat, liq, g, p)
    mg = (vz - mz * vf) / (vg - vf)
    return mz * uf + mg * (ug - uf) - uz


@njit(cache=True)
def _equilibrium_pressure(
    sat: NDArray[np.float64],
    liq: NDArray[np.float64],
    g: NDArray[np.float64],
    mz: float,
    uz: float,
    vz: float,
    p_guess: float,
) -> float:
    """Pressure [Pa] at which a two-phase mass mz [kg] with internal energy uz [J] fills vz
    [m³] in equilibrium; NaN when no root lies inside the tables.

    Secant from the guess (2-4 evaluations in practice); where it stalls or leaves the tables,
    a bracketing Illinois search over the whole table range takes over."""
    p_lo = g[G_P0]
    p_hi = g[G_P0] + (g[G_PN] - 1.0) / g[G_PINV]
    x0 = p_guess
    f0 = _equilibrium_residual(sat, liq, g, mz, uz, vz, x0)
    x1 = x0 + 1.0
    f1 = _equilibrium_residual(sat, liq, g, mz, uz, vz, x1)
    for _ in range(20):
        if f1 == f0:
            break
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        if not (p_lo < x2 < p_hi):
            break
        x0, f0 = x1, f1
        x1 = x2
        f1 = _equilibrium_residual(sat, liq, g, mz, uz, vz, x1)
        if abs(x1 - x0) < 1e-2:
            return x1
    # Fallback: bracket the root over the table range, then Illinois.
    a, b = p_lo, p_hi
    fa = _equilibrium_residual(sat, liq, g, mz, uz, vz, a)
    fb = _equilibrium_residual(sat, liq, g, mz, uz, vz, b)
    if fa > 0.0 or fb < 0.0:
        return math.nan
    side = 0
    c = b
    for _ in range(200):
        c_prev = c
        c = b - fb * (b - a) / (fb - fa)
        fc = _equilibrium_residual(sat, liq, g, mz, uz, vz, c)
        if fc > 0.0:
            b, fb = c, fc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = c, fc
            if side == -1:
                fb *= 0.5
            side = -1
        if b - a < 1e-3 or fc == 0.0 or abs(c - c_prev) < 1e-4:
            break
    return float(c)


@njit(cache=True)
def _substep(
    row: NDArray[np.float64],
    par: NDArray[np.float64],
    liq: NDArray[np.float64],
    sat: NDArray[np.float64],
    g: NDArray[np.float64],
    dt: float,
) -> int:
    """Advance one plant by dt [s] in place. Returns an INVALID_* code (0: fine)."""
    p = row[S_P]
    tr, ts, ms, tu, mu, mg = row[S_TR], row[S_TS], row[S_MS], row[S_TU], row[S_MU], row[S_MG]
    xch, xld, xht, xhx, xsp = row[S_XCH], row[S_XLD], row[S_XHT], row[S_XHX], row[S_XSP]
    vpzr, vrcs, cmetal = par[pp.K_VPZR], par[pp.K_VRCS], par[pp.K_CMETAL]

    # Properties at the start of the sub-step.
    ur, _, vr, _ = liquid_u_v(liq, g, tr)
    hr = ur + p * vr
    us, _, vs, _ = liquid_u_v(liq, g, ts)
    hs = us + p * vs
    uu, _, vu, _ = liquid_u_v(liq, g, tu)
    hu = uu + p * vu
    tsat, vf, uf, vg, ug = saturation_at(sat, liq, g, p)
    hf = uf + p * vf
    hfg = ug + p * vg - hf
    uch, _, vch, _ = liquid_u_v(liq, g, par[pp.K_TCH])
    hch = uch + p * vch

    # Flows and heat.
    w_ch = xch * par[pp.K_WCH]
    dp_ld = max(p - par[pp.K_PVCT], 0.0) / (par[pp.K_PREF] - par[pp.K_PVCT])
    w_ld = xld * par[pp.K_WLD] * math.sqrt(dp_ld)
    w_sp = xsp * par[pp.K_WSP] + par[pp.K_WBYP]
    q_rhr = xhx * par[pp.K_UARHR] * (tr - par[pp.K_TCCW])
    q_loss_rcs = par[pp.K_UALOSS] * (tr - par[pp.K_TAMB])
    q_heat = heater_power(xht, par)
    q_pzr = par[pp.K_UAPZR] * (tsat - par[pp.K_TAMB])
    vol_s = ms * vs
    vol_g = mg * vg
    frac_g = vol_g / vpzr
    q_pzr_g = frac_g * q_pzr
    q_pzr_s = q_pzr * vol_s / vpzr
    q_pzr_u = q_pzr - q_pzr_g - q_pzr_s

    # 1. RCS node: Newton on the new temperature, surge flow from the fixed volume.
    m_r = vrcs / vr
    m_star = m_r + dt * (w_ch - w_ld - w_sp)
    u_star = (
        m_r * ur
        + cmetal * tr
        + dt
        * (w_ch * hch - (w_ld + w_sp) * hr + par[pp.K_QRCP] + par[pp.K_QDECAY] - q_rhr - q_loss_rcs)
    )
    t_new = tr
    surge = 0.0
    for _ in range(30):
        u_t, du_t, v_t, dv_t = liquid_u_v(liq, g, t_new)
        m_t = vrcs / v_t
        dm_t = -vrcs * dv_t / (v_t * v_t)
        surge = m_star - m_t
        if surge >= 0.0:
            flux, h_eff = surge * hr, hr
        elif -surge <= ms:
            flux, h_eff = surge * hs, hs
        else:
            flux, h_eff = -(ms * hs) + (surge + ms) * hu, hu
        f = m_t * u_t + cmetal * t_new - u_star + flux
        df = dm_t * u_t + m_t * du_t + cmetal - h_eff * dm_t
        step = f / df
        t_new -= step
        if abs(step) < 1e-11:
            break
    u_t, _, v_t, _ = liquid_u_v(liq, g, t_new)
    surge = m_star - vrcs / v_t
    out_s = 0.0  # outsurge drawn from the surge region [kg]
    out_u = 0.0  # and from the upper liquid [kg]
    if surge < 0.0:
        out_s = min(-surge, ms)
        out_u = -surge - out_s

    # 2. Surge region (enthalpy form at constant p).
    ms_new = ms + max(surge, 0.0) - out_s
    hs_tot = ms * hs + max(surge, 0.0) * hr - out_s * hs - q_pzr_s * dt
    if ms_new > _TINY_MASS:
        h_mix = hs_tot / ms_new
        ts_new = liquid_temperature_from_h(liq, g, h_mix, p, ts if ms > _TINY_MASS else tr)
        m_mix = ms_new * (1.0 - math.exp(-dt / par[pp.K_TAUMIX]))
        e_mix = m_mix * h_mix
        ms_new -= m_mix
        _, _, vs_new, _ = liquid_u_v(liq, g, ts_new)
    else:
        # The region empties: what it still holds joins the upper liquid.
        m_mix = max(ms_new, 0.0)
        e_mix = hs_tot
        ms_new = 0.0
        ts_new = tr
        vs_new = vr
    vol_s_new = ms_new * vs_new

    # 3. Saturated zone: mass and internal energy after all transfers.
    if out_u > mu:
        return INVALID_PZR_EMPTY
    mz = mu + mg + m_mix + w_sp * dt - out_u
    uz = (
        mu * uu
        + mg * ug
        + e_mix
        + w_sp * dt * hr
        - out_u * hu
        + (q_heat - q_pzr_g - q_pzr_u) * dt
        + p * (vol_s_new - vol_s)
    )
    vz = vpzr - vol_s_new
    # Explicit condensation of vapor onto spray, walls and subcooled liquid.
    w_cond = w_sp * max(hf - hr, 0.0) / hfg + q_pzr_g / hfg
    w_cond += par[pp.K_KINT] * max(tsat - tu, 0.0) / hfg
    mg_star = mg - min(w_cond * dt, 0.9 * mg)
    mu_star = mz - mg_star
    if mu_star <= _TINY_MASS:
        return INVALID_PZR_EMPTY

    # Subcooled-liquid pressure: vapor alone fills the space left (fixed point on u_g, v_l).
    # One pass decides in the common case (liquid clearly at saturation); iterate otherwise.
    p_new = p
    tu_new = tu
    tsat_new = tsat
    for it in range(8):
        p_prev = p_new
        ug_new, _ = lookup(sat, SAT_UG, g[G_P0], g[G_PINV], g[G_PN], p_new)
        tu_new = liquid_temperature_from_u(liq, g, (uz - mg_star * ug_new) / mu_star, tu_new)
        _, _, vl_new, _ = liquid_u_v(liq, g, tu_new)
        vol_g_new = vz - mu_star * vl_new
        if vol_g_new <= STEAM_MIN_FRACTION * vpzr:
            return INVALID_PZR_SOLID
        p_new = pressure_from_vg(sat, g, vol_g_new / mg_star, p_new)
        tsat_new, _ = lookup(sat, SAT_T, g[G_P0], g[G_PINV], g[G_PN], p_new)
        if (it == 0 and tu_new > tsat_new + 0.01) or abs(p_new - p_prev) < 1e-2:
            break
    mg_new = mg_star
    if tu_new >= tsat_new:
        # Liquid at or above saturation: flash or condense to equilibrium.
        p_new = _equilibrium_pressure(sat, liq, g, mz, uz, vz, p + row[S_DP])
        if not math.isfinite(p_new):
            return INVALID_SOLVER
        _, vf_new, _, vg_new, _ = saturation_at(sat, liq, g, p_new)
        mg_new = (vz - mz * vf_new) / (vg_new - vf_new)
        if mg_new * vg_new <= STEAM_MIN_FRACTION * vpzr:
            return INVALID_PZR_SOLID
    mu_new = mz - mg_new
    if mu_new <= _TINY_MASS:
        return INVALID_PZR_EMPTY
    ug_new, _ = lookup(sat, SAT_UG, g[G_P0], g[G_PINV], g[G_PN], p_new)
    # The liquid takes exactly the energy the vapor does not hold: closure by construction.
    tu_new = liquid_temperature_from_u(liq, g, (uz - mg_new * ug_new) / mu_new, tu_new)

    # Bookkeeping of what crossed the boundary.
    row[S_MIN] += w_ch * dt
    row[S_MOUT] += w_ld * dt
    row[S_EIN] += (w_ch * hch + par[pp.K_QRCP] + par[pp.K_QDECAY] + q_heat) * dt
    row[S_EOUT] += (w_ld * hr + q_rhr + q_loss_rcs + q_pzr) * dt

    row[S_TR], row[S_TS], row[S_MS] = t_new, ts_new, ms_new
    row[S_TU], row[S_MU], row[S_MG], row[S_P] = tu_new, mu_new, mg_new, p_new
    row[S_DP] = p_new - p

    vg_chk, _ = lookup(sat, SAT_VG, g[G_P0], g[G_PINV], g[G_PN], p_new)
    liquid_fraction = 1.0 - mg_new * vg_chk / vpzr
    if not (P_VALID_MIN_PA <= p_new <= P_VALID_MAX_PA):
        return INVALID_PRESSURE
    if not (T_VALID_MIN_C <= t_new <= T_VALID_MAX_C):
        return INVALID_TEMPERATURE
    if liquid_fraction < LIQUID_MIN_FRACTION:
        return INVALID_PZR_EMPTY
    return INVALID_NONE


@njit(cache=True)
def advance(
    state: NDArray[np.float64],
    setpoints: NDArray[np.float64],
    par: NDArray[np.float64],
    liq: NDArray[np.float64],
    sat: NDArray[np.float64],
    g: NDArray[np.float64],
    history: NDArray[np.float64],
    history_count: NDArray[np.int64],
    seconds: int,
    substeps: int,
) -> None:
    """Advance every valid plant by ``seconds`` 1-s steps of ``substeps`` sub-steps each.

    A plant that leaves the model's validity is restored to its last valid state, flagged
    (``S_VALID`` = 0, ``S_REASON``) and frozen from then on."""
    n = state.shape[0]
    dt = 1.0 / substeps
    backup = np.empty(N_STATE)
    for i in range(n):
        row = state[i]
        if row[S_VALID] == 0.0:
            continue
        for _ in range(seconds):
            _move_devices(row, setpoints[i], par[i])
            backup[:] = row
            code = INVALID_NONE
            for _ in range(substeps):
                code = _substep(row, par[i], liq, sat, g, dt)
                if code != INVALID_NONE:
                    break
            if code != INVALID_NONE:
                row[:] = backup
                row[S_VALID] = 0.0
                row[S_REASON] = code
                break
            row[S_TIME] += 1.0
            if int(row[S_TIME]) % 60 == 0:
                history[i, history_count[i] % HISTORY_LEN] = row[S_TR]
                history_count[i] += 1
