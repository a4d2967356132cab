"""The revised heater staging at hot conditions, and the plant's holding limit.

The default plant stages its backup banks behind the heater demand, so that at every
temperature of the task the heater-off, spray-open state pulls pressure down below the lowest
target the PT curve allows, and the heater raises it (plant-model.md, hot-condition rows)."""

from __future__ import annotations

import pytest
from scripts.plant_report import hot_rows

from npprl.envs.mdp import TOLERANCE, pressure_range_at
from npprl.plant import Plant, PlantParams
from npprl.plant.capability import holding_problem, lowest_holdable_temperature_c
from tests.plant.helpers import devices, hold

HOT = [(150.0, 22.0), (150.0, 40.0), (178.0, 22.0), (178.0, 40.0)]


@pytest.mark.parametrize(("temperature", "pressure"), HOT)
def test_hot_spray_lowers_and_heater_raises_pressure(temperature: float, pressure: float) -> None:
    r = hot_rows(temperature, pressure)
    assert r["spray_on"] <= -1.5  # full spray, heater off: at least 0.3 kg/cm²/min down
    assert r["spray_on"] < r["spray_off"] - 1.0
    assert r["heater_on"] >= r["heater_off"] + 2.0
    assert r["heater_on"] > 2.0


@pytest.mark.parametrize("temperature", [110.0, 150.0, 178.0])
def test_pressure_can_be_pulled_below_every_allowed_target(temperature: float) -> None:
    """Heater off, spray open, 30 min from 30 kg/cm²: below the lowest allowed target."""
    plant = hold(
        50.0,
        devices(heater=0.0, spray=1.0),
        30,
        temperature_c=temperature,
        pressure_kgcm2=30.0,
        params=PlantParams(),
    )
    assert plant.valid[0]
    assert plant.pressure_kgcm2[0] < pressure_range_at(temperature)[0]


def test_always_on_backups_could_not_pull_pressure_down_when_hot() -> None:
    """The v0.1 plant (backup banks always on): the spray loses to 1.38 MW at 178 °C."""
    old = hold(
        50.0,
        devices(heater=0.0, spray=1.0),
        30,
        temperature_c=178.0,
        pressure_kgcm2=24.0,
        params=PlantParams(backup_heaters_staged=False),
    )
    new = hold(
        50.0,
        devices(heater=0.0, spray=1.0),
        30,
        temperature_c=178.0,
        pressure_kgcm2=24.0,
        params=PlantParams(),
    )
    assert old.pressure_kgcm2[0] > pressure_range_at(178.0)[0]
    assert new.pressure_kgcm2[0] < old.pressure_kgcm2[0] - 2.0


def test_heater_power_is_staged_behind_the_demand() -> None:
    """Heater off is no heat at all (no always-on banks); full demand is every bank."""
    staged, always = PlantParams(), PlantParams(backup_heaters_staged=False)
    for params, expected_off in ((staged, 0.0), (always, always.heater_backup_w)):
        plant = Plant(1, params=params)
        plant.reset(level_pct=50.0, pressure_kgcm2=26.0, temperature_c=80.0, devices=[0.0] * 5)
        e0 = plant.inventory()["energy_in_j"][0]
        plant.step([0.0, 0.0, 0.0, 0.0, 0.0], seconds=10)
        e1 = plant.inventory()["energy_in_j"][0]
        plant.step([0.0, 0.0, 1.0, 0.0, 0.0], seconds=10)
        e2 = plant.inventory()["energy_in_j"][0]
        rcs = params.rcp_heat_w + params.decay_heat_w
        assert (e1 - e0) / 10.0 - rcs == pytest.approx(expected_off, rel=1e-9, abs=1e-6)
        full = params.heater_proportional_w + params.heater_backup_w
        assert (e2 - e1) / 10.0 - rcs == pytest.approx(full, rel=1e-9)


def test_lowest_holdable_temperature_agrees_with_settle() -> None:
    params = PlantParams()
    t_min = lowest_holdable_temperature_c(params, 25.0)
    assert 80.0 < t_min < 95.0
    plant = Plant(1, params=params)
    below = plant.settle(
        pressure_kgcm2=25.0, level_pct=50.0, temperature_c=t_min - 1.0, heater=0.08, charging=1.0
    )
    above = plant.settle(
        pressure_kgcm2=25.0, level_pct=50.0, temperature_c=t_min + 1.0, heater=0.08, charging=1.0
    )
    assert not below.feasible[0] and below.devices[0, 3] == 1.0  # RHR Hx cannot do more
    assert above.feasible[0]


def test_holding_problem_names_the_heat_balance() -> None:
    params = PlantParams()
    assert holding_problem(params, 25.0, 110.0, float(TOLERANCE[2])) is None
    why = holding_problem(params, 25.0, 80.0, float(TOLERANCE[2]))
    assert why is not None
    assert "cannot be held" in why and "RHR Hx" in why and "RCP and decay heat" in why
    hot_pumps = params.replace(rcp_heat_w=25e6)
    assert lowest_holdable_temperature_c(hot_pumps, 25.0) > lowest_holdable_temperature_c(
        params, 25.0
    )
