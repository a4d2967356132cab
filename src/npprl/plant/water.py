"""Water and steam properties from IAPWS-IF97 (CoolProp's ``IF97`` backend), tabulated once.

The model needs two families of properties:

* the saturation line by pressure: saturation temperature, saturated-vapor specific volume
  and internal energy;
* liquid water by temperature: specific volume and internal energy of the saturated liquid
  at that temperature. Liquid is treated as a function of temperature alone (its
  compressibility is neglected, see ``docs/plant-model.md``); ``liquid_compression_error``
  measures what that costs against the compressed-liquid library values.

Both are tabulated on uniform grids at import (about 0.1 s, kept in memory for the process) and
interpolated linearly in the kernel, so that value and slope come from one lookup.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import NamedTuple

import numpy as np
from CoolProp.CoolProp import PropsSI
from numba import njit
from numpy.typing import ArrayLike, NDArray

from npprl.plant.params import KGCM2_TO_PA

BACKEND = "IF97::Water"

T_MIN_C = 5.0
"""Lowest tabulated liquid temperature [°C]."""
T_MAX_C = 345.0
"""Highest tabulated liquid temperature [°C]."""
T_STEP_C = 0.05
P_MIN_PA = 0.5 * KGCM2_TO_PA
"""Lowest tabulated saturation pressure [Pa]."""
P_MAX_PA = 110.0 * KGCM2_TO_PA
"""Highest tabulated saturation pressure [Pa]."""
P_STEP_PA = 0.01 * KGCM2_TO_PA

# Rows of the tables.
LIQ_U, LIQ_V = 0, 1  # liquid table by temperature: internal energy [J/kg], volume [m³/kg]
SAT_T, SAT_VG, SAT_UG = 0, 1, 2  # saturation table by pressure: T_sat [°C], v_g, u_g
# Entries of the grid vector.
G_T0, G_TINV, G_TN, G_P0, G_PINV, G_PN = range(6)


class WaterTables(NamedTuple):
    liquid: NDArray[np.float64]  # (2, nT) by temperature
    saturation: NDArray[np.float64]  # (3, nP) by pressure
    grid: NDArray[np.float64]  # (6,) T0, 1/dT, nT, P0, 1/dP, nP
    t_c: NDArray[np.float64]
    p_pa: NDArray[np.float64]


def _props(
    out: str, name1: str, x1: NDArray[np.float64], name2: str, x2: float
) -> NDArray[np.float64]:
    return np.asarray(PropsSI(out, name1, x1, name2, x2, BACKEND), dtype=np.float64)


@cache
def tables() -> WaterTables:
    """The property tables (built on first use, then cached for the process)."""
    t_c = np.linspace(T_MIN_C, T_MAX_C, round((T_MAX_C - T_MIN_C) / T_STEP_C) + 1)
    t_k = t_c + 273.15
    liquid = np.stack([_props("U", "T", t_k, "Q", 0.0), 1.0 / _props("D", "T", t_k, "Q", 0.0)])
    p_pa = np.linspace(P_MIN_PA, P_MAX_PA, round((P_MAX_PA - P_MIN_PA) / P_STEP_PA) + 1)
    saturation = np.stack(
        [
            _props("T", "P", p_pa, "Q", 1.0) - 273.15,
            1.0 / _props("D", "P", p_pa, "Q", 1.0),
            _props("U", "P", p_pa, "Q", 1.0),
        ]
    )
    grid = np.array(
        [
            t_c[0],
            1.0 / (t_c[1] - t_c[0]),
            float(t_c.size),
            p_pa[0],
            1.0 / (p_pa[1] - p_pa[0]),
            float(p_pa.size),
        ]
    )
    for a in (liquid, saturation, grid):
        a.setflags(write=False)
    return WaterTables(liquid, saturation, grid, t_c, p_pa)


@njit(cache=True, inline="always")
def lookup(
    table: NDArray[np.float64], row: int, x0: float, inv_dx: float, n: float, x: float
) -> tuple[float, float]:
    """Linear interpolation on a uniform grid: (value, slope). Clamps to the end segments."""
    s = (x - x0) * inv_dx
    i = int(s)
    if i < 0:
        i = 0
    elif i > n - 2:
        i = int(n) - 2
    a = table[row, i]
    b = table[row, i + 1]
    return a + (b - a) * (s - i), (b - a) * inv_dx


@njit(cache=True, inline="always")
def liquid_u_v(
    liq: NDArray[np.float64], g: NDArray[np.float64], t_c: float
) -> tuple[float, float, float, float]:
    """Liquid (u [J/kg], du/dT, v [m³/kg], dv/dT) at temperature t_c [°C]."""
    u, du = lookup(liq, LIQ_U, g[G_T0], g[G_TINV], g[G_TN], t_c)
    v, dv = lookup(liq, LIQ_V, g[G_T0], g[G_TINV], g[G_TN], t_c)
    return u, du, v, dv


@njit(cache=True, inline="always")
def saturation_at(
    sat: NDArray[np.float64], liq: NDArray[np.float64], g: NDArray[np.float64], p_pa: float
) -> tuple[float, float, float, float, float]:
    """Saturation at p_pa [Pa]: (T_sat [°C], v_f, u_f, v_g, u_g). Liquid from the T table."""
    tsat, _ = lookup(sat, SAT_T, g[G_P0], g[G_PINV], g[G_PN], p_pa)
    vg, _ = lookup(sat, SAT_VG, g[G_P0], g[G_PINV], g[G_PN], p_pa)
    ug, _ = lookup(sat, SAT_UG, g[G_P0], g[G_PINV], g[G_PN], p_pa)
    uf, _, vf, _ = liquid_u_v(liq, g, tsat)
    return tsat, vf, uf, vg, ug


@njit(cache=True, inline="always")
def _segment(x0: float, inv_dx: float, n: float, x: float) -> int:
    i = int((x - x0) * inv_dx)
    if i < 0:
        return 0
    if i > n - 2:
        return int(n) - 2
    return i


@njit(cache=True, inline="always")
def _invert(
    table: NDArray[np.float64],
    row: int,
    other: int,
    weight: float,
    x0: float,
    inv_dx: float,
    n: float,
    y: float,
    x_guess: float,
) -> float:
    """The grid coordinate x at which the piecewise-linear, monotonic table values
    ``table[row] + weight * table[other]`` equal y (the one segment walk of every inversion).

    The answer lies on one segment: start at the guess's segment and walk until the linear
    solution falls inside it (usually at once). Beyond the table the end segments extend
    linearly; NaN if the walk does not end."""
    i = _segment(x0, inv_dx, n, x_guess)
    for _ in range(int(n)):
        a = table[row, i] + weight * table[other, i]
        b = table[row, i + 1] + weight * table[other, i + 1]
        s = (y - a) / (b - a)
        if s < 0.0 and i > 0:
            i -= 1
        elif s > 1.0 and i < n - 2:
            i += 1
        else:
            return float(x0 + (i + s) / inv_dx)
    return math.nan


@njit(cache=True)
def liquid_temperature_from_u(
    liq: NDArray[np.float64], g: NDArray[np.float64], u: float, t_guess: float
) -> float:
    """Invert the liquid internal energy: T [°C] with u_f(T) = u [J/kg]."""
    return _invert(liq, LIQ_U, LIQ_V, 0.0, g[G_T0], g[G_TINV], g[G_TN], u, t_guess)


@njit(cache=True)
def liquid_temperature_from_h(
    liq: NDArray[np.float64], g: NDArray[np.float64], h: float, p_pa: float, t_guess: float
) -> float:
    """Invert the liquid enthalpy h = u(T) + p v(T) [J/kg] at pressure p_pa [Pa]: T [°C]."""
    return _invert(liq, LIQ_U, LIQ_V, p_pa, g[G_T0], g[G_TINV], g[G_TN], h, t_guess)


@njit(cache=True)
def pressure_from_vg(
    sat: NDArray[np.float64], g: NDArray[np.float64], vg: float, p_guess: float
) -> float:
    """Invert saturated-vapor volume: the pressure [Pa] at which v_g(p) = vg [m³/kg] (the
    table decreases)."""
    return _invert(sat, SAT_VG, SAT_VG, 0.0, g[G_P0], g[G_PINV], g[G_PN], vg, p_guess)


# ---------------------------------------------------------------------------------------------
# NumPy-facing helpers (the same interpolation as the kernel, for settling, docs and tests)


def _from_table(axis: str, row: int, doc: str) -> Callable[[ArrayLike], NDArray[np.float64]]:
    """A NumPy function of pressure [Pa] (``axis`` "p") or temperature [°C] ("t"): the same
    linear interpolation on the same table as the kernel."""

    def interpolate(x: ArrayLike) -> NDArray[np.float64]:
        tb = tables()
        grid, table = (tb.p_pa, tb.saturation) if axis == "p" else (tb.t_c, tb.liquid)
        return np.asarray(np.interp(np.asarray(x, dtype=np.float64), grid, table[row]))

    interpolate.__doc__ = doc
    return interpolate


saturation_temperature_c = _from_table("p", SAT_T, "T_sat [°C] at pressure [Pa].")
vapor_volume = _from_table("p", SAT_VG, "Saturated-vapor volume [m³/kg] at pressure [Pa].")
vapor_internal_energy = _from_table(
    "p", SAT_UG, "Saturated-vapor internal energy [J/kg] at pressure [Pa]."
)
liquid_internal_energy = _from_table("t", LIQ_U, "Liquid internal energy [J/kg] at T [°C].")
liquid_volume = _from_table("t", LIQ_V, "Liquid specific volume [m³/kg] at T [°C].")


def liquid_enthalpy(temperature_c: ArrayLike, pressure_pa: ArrayLike) -> NDArray[np.float64]:
    """Liquid specific enthalpy u + p v [J/kg] in the model's liquid approximation."""
    return liquid_internal_energy(temperature_c) + np.asarray(pressure_pa) * liquid_volume(
        temperature_c
    )


def library(
    out: str,
    temperature_c: float | None = None,
    pressure_pa: float | None = None,
    quality: float | None = None,
) -> float:
    """One property straight from the library (for tests and docs), CoolProp's SI names."""
    pairs: list[tuple[str, float]] = []
    if temperature_c is not None:
        pairs.append(("T", temperature_c + 273.15))
    if pressure_pa is not None:
        pairs.append(("P", pressure_pa))
    if quality is not None:
        pairs.append(("Q", quality))
    if len(pairs) != 2:
        raise ValueError("library() needs exactly two of temperature_c, pressure_pa, quality")
    (n1, x1), (n2, x2) = pairs
    return float(PropsSI(out, n1, x1, n2, x2, BACKEND))


def liquid_compression_error(temperature_c: float, pressure_pa: float) -> tuple[float, float]:
    """Relative error of the model's liquid (saturated at T) against compressed liquid at
    (T, p): (density error, internal-energy error). Both are fractions."""
    rho_model = 1.0 / float(liquid_volume(temperature_c))
    u_model = float(liquid_internal_energy(temperature_c))
    rho_lib = library("D", temperature_c=temperature_c, pressure_pa=pressure_pa)
    u_lib = library("U", temperature_c=temperature_c, pressure_pa=pressure_pa)
    return rho_model / rho_lib - 1.0, u_model / u_lib - 1.0
