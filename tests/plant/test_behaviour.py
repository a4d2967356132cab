"""The behaviour table of plant-model.md, row by row, and monotonicity over a grid.

Each row starts at P = 26 kg/cm², T = 80 °C with the devices of ``helpers.BASE`` held from
t = 0, unless the row says otherwise."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from npprl.plant import DEVICES, Plant, water
from npprl.plant.limits import LEVEL_MAX_PCT, Violation
from tests.plant.helpers import devices, hold

LEVELS = [50.0, 30.0]


@pytest.mark.parametrize("level", LEVELS)
def test_spray_lowers_pressure_by_3_or_more_in_5_min(level: float) -> None:
    full = hold(level, devices(spray=1.0), 5).pressure_kgcm2[0]
    closed = hold(level, devices(spray=0.0), 5).pressure_kgcm2[0]
    assert closed - full >= 3.0
    assert full < 26.0 < closed


@pytest.mark.parametrize("level", LEVELS)
def test_heater_raises_pressure_by_2_to_10_in_30_min(level: float) -> None:
    on = hold(level, devices(heater=1.0), 30).pressure_kgcm2[0]
    off = hold(level, devices(heater=0.0), 30).pressure_kgcm2[0]
    assert 2.0 <= on - off <= 10.0


@pytest.mark.parametrize("level", LEVELS)
def test_charging_without_letdown_raises_level_6_to_18_in_5_min(level: float) -> None:
    plant = hold(level, devices(charging=1.0, letdown=0.0), 5)
    assert 6.0 <= plant.level_pct[0] - level <= 18.0


@pytest.mark.parametrize("level", LEVELS)
def test_letdown_without_charging_lowers_level_6_to_18_in_5_min(level: float) -> None:
    plant = hold(level, devices(charging=0.0, letdown=1.0), 5)
    assert -18.0 <= plant.level_pct[0] - level <= -6.0


@pytest.mark.parametrize("level", LEVELS)
def test_rhr_closed_heats_25_to_55_in_1_h_and_raises_level_and_pressure(level: float) -> None:
    plant = hold(level, devices(rhr_hx_discharge=0.0), 60)
    assert 25.0 <= plant.temperature_c[0] - 80.0 <= 55.0
    assert plant.level_pct[0] > level + 5.0
    assert plant.pressure_kgcm2[0] > 26.0 + 3.0


@pytest.mark.parametrize("level", LEVELS)
def test_rhr_open_heats_only_2_to_12_in_1_h(level: float) -> None:
    plant = hold(level, devices(rhr_hx_discharge=1.0), 60)
    assert 2.0 <= plant.temperature_c[0] - 80.0 <= 12.0


@pytest.mark.parametrize("level", LEVELS)
def test_rhr_open_settles_85_to_100_within_6_h_from_120(level: float) -> None:
    # As written (spray 0.3) the heaters out-run the spray: pressure climbs to ~47 kg/cm², the
    # letdown flow climbs with it and the PZR drains after ~2 h (docs/plant-model.md). Spray
    # 0.45 holds pressure near 26 kg/cm², which keeps this row about temperature.
    dev = devices(rhr_hx_discharge=1.0, spray=0.45)
    plant = hold(level, dev, 330, temperature_c=120.0)
    t_55 = plant.temperature_c[0]
    plant.step(dev, seconds=1800)
    assert plant.valid[0]
    assert 85.0 <= plant.temperature_c[0] <= 100.0
    assert abs(plant.temperature_c[0] - t_55) < 1.0  # settled: < 1 °C in the last half hour


def test_rhr_row_as_written_drains_the_pzr_and_is_flagged() -> None:
    plant = hold(50.0, devices(rhr_hx_discharge=1.0), 360, temperature_c=120.0)
    assert not plant.valid[0]
    assert plant.invalid_reason[0] == "pzr_empty"
    assert np.isfinite(plant.pressure_kgcm2).all()


def test_thermal_expansion_insurge_matches_densities() -> None:
    """Heating 80 -> 176 °C at constant RCS mass pushes V_rcs (rho_80 / rho_176 - 1) into the
    PZR (about 20.6 m³). Charging and letdown are shut; spray holds pressure near 26 kg/cm²."""
    plant = Plant(1)
    dev = np.array([0.0, 0.0, 0.5, 0.0, 0.3])
    plant.reset(level_pct=25.0, pressure_kgcm2=26.0, temperature_c=80.0, devices=dev)
    inv0 = plant.inventory()
    pzr_liquid0 = 37.0 * plant.level_pct[0] / 100.0
    while plant.temperature_c[0] < 176.0:
        dev[4] = np.clip(0.3 + 0.5 * (plant.pressure_kgcm2[0] - 26.0), 0.0, 1.0)
        plant.step(dev, seconds=10)
        assert plant.valid[0]
    inv = plant.inventory()
    t_end = float(plant.temperature_c[0])
    assert t_end < 176.2
    assert inv["mass_in_kg"][0] == 0.0 and inv["mass_out_kg"][0] == 0.0
    rho_80 = water.library("D", temperature_c=80.0, quality=0.0)
    rho_end = water.library("D", temperature_c=t_end, quality=0.0)
    expected_m3 = 230.0 * (rho_80 / rho_end - 1.0)
    assert 20.0 < expected_m3 < 21.5
    moved_kg = 230.0 / water.liquid_volume(80.0) - 230.0 / water.liquid_volume(t_end)
    assert moved_kg / rho_end == pytest.approx(expected_m3, rel=0.02)
    # All of it is in the PZR (closure), where hotter water takes somewhat more room.
    assert inv["mass_kg"][0] == pytest.approx(inv0["mass_kg"][0], rel=1e-12)
    grown_m3 = 37.0 * plant.level_pct[0] / 100.0 - pzr_liquid0
    assert expected_m3 <= grown_m3 <= 1.3 * expected_m3


# ----------------------------------------------------------------------------- 90% level
def test_90_percent_level_spray_and_heater_rows_hold() -> None:
    assert (
        hold(90.0, devices(spray=0.0), 5).pressure_kgcm2[0]
        - hold(90.0, devices(spray=1.0), 5).pressure_kgcm2[0]
        >= 3.0
    )
    on = hold(90.0, devices(heater=1.0), 30).pressure_kgcm2[0]
    off = hold(90.0, devices(heater=0.0), 30).pressure_kgcm2[0]
    assert 2.0 <= on - off <= 10.0
    plant = hold(90.0, devices(charging=0.0, letdown=1.0), 5)
    assert -18.0 <= plant.level_pct[0] - 90.0 <= -6.0
    plant = hold(90.0, devices(rhr_hx_discharge=1.0), 60)
    assert 2.0 <= plant.temperature_c[0] - 80.0 <= 12.0


@pytest.mark.parametrize(
    ("dev", "minutes"),
    [(devices(charging=1.0, letdown=0.0), 5), (devices(rhr_hx_discharge=0.0), 60)],
)
def test_90_percent_level_filling_rows_reach_the_high_level_limit(
    dev: list[float], minutes: float
) -> None:
    """Rows that add ~10% of level cannot fit above 90%: the level limit is crossed and the
    PZR then goes solid, which the model flags (never NaN)."""
    plant = Plant(1)
    plant.reset(level_pct=90.0, pressure_kgcm2=26.0, temperature_c=80.0, devices=dev)
    crossed = False
    for _ in range(round(minutes)):
        plant.step(dev, seconds=60)
        crossed |= bool(plant.violation[0] == Violation.LEVEL_HIGH)
        assert np.isfinite(plant.level_pct).all() and np.isfinite(plant.pressure_kgcm2).all()
    assert crossed or plant.level_pct[0] > LEVEL_MAX_PCT
    assert not plant.valid[0]
    assert plant.invalid_reason[0] == "pzr_solid"


# --------------------------------------------------------------------------- monotonicity
GRID = list(itertools.product([90.0, 50.0, 30.0], [22.0, 30.0], [80.0, 150.0]))
SETTINGS = [0.0, 0.25, 0.5, 0.75, 1.0]


def _sweep(device: str, minutes: int, base: list[float]) -> Plant:
    """One plant per (grid state, setting of ``device``), everything else at ``base``."""
    j = DEVICES.index(device)
    dev = np.tile(base, (len(GRID) * len(SETTINGS), 1))
    dev[:, j] = np.tile(SETTINGS, len(GRID))
    states = np.repeat(np.array(GRID), len(SETTINGS), axis=0)
    plant = Plant(len(dev))
    plant.reset(
        level_pct=states[:, 0], pressure_kgcm2=states[:, 1], temperature_c=states[:, 2], devices=dev
    )
    plant.step(dev, seconds=minutes * 60)
    return plant


def _assert_monotone(values: np.ndarray, valid: np.ndarray, increasing: bool) -> None:
    v = values.reshape(len(GRID), len(SETTINGS))
    ok = valid.reshape(len(GRID), len(SETTINGS))
    d = np.diff(v, axis=1) * (1 if increasing else -1)
    both = ok[:, 1:] & ok[:, :-1]
    assert both.sum() > 0.8 * both.size
    assert (d[both] >= -1e-9).all(), d[both].min()


@pytest.mark.parametrize("base", [devices(), devices(heater=1.0, spray=0.0, letdown=0.3)])
def test_more_spray_never_raises_pressure(base: list[float]) -> None:
    plant = _sweep("spray", 5, base)
    _assert_monotone(plant.pressure_kgcm2, plant.valid, increasing=False)


@pytest.mark.parametrize("base", [devices(), devices(spray=1.0)])
def test_more_heater_never_lowers_pressure(base: list[float]) -> None:
    plant = _sweep("heater", 10, base)
    _assert_monotone(plant.pressure_kgcm2, plant.valid, increasing=True)


@pytest.mark.parametrize("base", [devices(), devices(letdown=1.0, rhr_hx_discharge=1.0)])
def test_more_charging_never_lowers_level(base: list[float]) -> None:
    plant = _sweep("charging", 5, base)
    _assert_monotone(plant.level_pct, plant.valid, increasing=True)


@pytest.mark.parametrize("base", [devices(), devices(heater=1.0, spray=1.0, letdown=0.7)])
def test_more_rhr_flow_never_raises_temperature(base: list[float]) -> None:
    plant = _sweep("rhr_hx_discharge", 20, base)
    _assert_monotone(plant.temperature_c, plant.valid, increasing=False)
