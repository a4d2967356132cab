"""Helpers of the plant tests: the behaviour table's plant and devices, a held plant."""

from __future__ import annotations

from npprl.plant import DEVICES, Plant, PlantParams

# The behaviour table is specified with the backup banks on (plant-model.md: "backup heaters
# on"): the v0.1 heater mode. Rows for the default, staged banks are in test_hot_and_capability.
TABLE_PARAMS = PlantParams(backup_heaters_staged=False)

# The behaviour table's held devices: charging, letdown, heater, RHR Hx discharge, spray.
BASE = {"charging": 0.5, "letdown": 0.5, "heater": 0.5, "rhr_hx_discharge": 0.5, "spray": 0.3}


def devices(**changes: float) -> list[float]:
    d = dict(BASE)
    for name, value in changes.items():
        assert name in d, name
        d[name] = value
    return [d[name] for name in DEVICES]


def hold(
    level: float,
    dev: list[float],
    minutes: float,
    temperature_c: float = 80.0,
    pressure_kgcm2: float = 26.0,
    substeps: int = 1,
    params: PlantParams = TABLE_PARAMS,
) -> Plant:
    """One plant from (P, V, T), devices held from t = 0 (the behaviour table's plant unless
    ``params`` says otherwise)."""
    plant = Plant(1, params=params, substeps=substeps)
    plant.reset(
        level_pct=level, pressure_kgcm2=pressure_kgcm2, temperature_c=temperature_c, devices=dev
    )
    plant.step(dev, seconds=round(minutes * 60))
    return plant
