"""The kernel's separate physical functions on their own, against a reference: the
equilibrium flash against IF97 (CoolProp), the heater staging and the device motion against
their stated laws. (The sub-step itself is one function for speed; its physics is tested
through the plant in test_behaviour.py, test_numerics.py and test_validation.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from npprl.plant import PlantParams
from npprl.plant import kernel as k
from npprl.plant import params as pp
from npprl.plant.water import library, tables

KG = pp.KGCM2_TO_PA


@pytest.mark.parametrize("quality", [0.02, 0.2])
@pytest.mark.parametrize("pressure_kgcm2", [5.0, 25.0, 60.0])
def test_an_equilibrium_flash_lands_on_if97_saturation(
    quality: float, pressure_kgcm2: float
) -> None:
    """A saturated two-phase zone built from IF97 (mass, internal energy, volume): the
    kernel's equilibrium solve gives back its pressure, from a guess 3% off."""
    t = tables()
    p0 = pressure_kgcm2 * KG
    vf = 1.0 / library("D", pressure_pa=p0, quality=0.0)
    vg = 1.0 / library("D", pressure_pa=p0, quality=1.0)
    uf = library("U", pressure_pa=p0, quality=0.0)
    ug = library("U", pressure_pa=p0, quality=1.0)
    mz = 10_000.0
    mg = quality * mz
    uz, vz = mz * uf + mg * (ug - uf), mz * vf + mg * (vg - vf)
    p = k._equilibrium_pressure(t.saturation, t.liquid, t.grid, mz, uz, vz, 0.97 * p0)
    assert p == pytest.approx(p0, rel=3e-4)


def test_heater_power_stages_the_backup_banks_behind_the_demand() -> None:
    base = PlantParams()
    staged = pp.params_matrix([base])[0]
    always = pp.params_matrix([base.replace(backup_heaters_staged=False)])[0]
    full = base.heater_proportional_w + base.heater_backup_w
    assert k.heater_power(0.0, staged) == 0.0
    assert k.heater_power(0.5, staged) == pytest.approx(0.5 * full)
    assert k.heater_power(1.0, staged) == pytest.approx(full)
    assert k.heater_power(0.0, always) == pytest.approx(base.heater_backup_w)  # v0.1
    assert k.heater_power(0.5, always) == pytest.approx(
        0.5 * base.heater_proportional_w + base.heater_backup_w
    )


def test_devices_move_as_the_paper_toggles_them() -> None:
    """Charging and letdown: one toggle step per second towards the setpoint, never past
    it by more than a step; heater, RHR Hx and spray: at the setpoint (no rate limit)."""
    par = pp.params_matrix([PlantParams()])[0]
    step = PlantParams().valve_step
    row = np.zeros(k.N_STATE)
    row[k.S_XCH : k.S_XCH + 5] = 0.5
    sp = np.array([1.0, 0.0, 0.9, 0.1, 0.7])
    k._move_devices(row, sp, par)
    np.testing.assert_allclose(
        row[k.S_XCH : k.S_XCH + 5], [0.5 + step, 0.5 - step, 0.9, 0.1, 0.7], rtol=1e-12
    )
    row[k.S_XCH] = 0.99
    k._move_devices(row, sp, par)  # less than a step from the setpoint: stays
    assert row[k.S_XCH] == 0.99
    row[k.S_XLD] = 0.01
    k._move_devices(row, np.array([1.0, 0.02, 0.9, 0.1, 0.7]), par)  # within a step: stays
    assert row[k.S_XLD] == 0.01
