from __future__ import annotations

import math
from pathlib import Path

import pytest

from npprl.plant import Plant, PlantParams


def test_defaults_are_the_documented_ones() -> None:
    p = PlantParams()
    assert p.pzr_volume_m3 == 37.0
    assert p.rcs_volume_m3 == 230.0
    assert p.heater_backup_w == 1.38e6
    assert p.valve_step == 0.0376
    assert math.isinf(p.direct_device_rate_per_s)


def test_frozen() -> None:
    with pytest.raises(AttributeError):
        PlantParams().pzr_volume_m3 = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("pzr_volume_m3", -1.0, "pzr_volume_m3 = -1.0 m³: must be > 0"),
        ("rcs_volume_m3", 0.0, "rcs_volume_m3 = 0.0 m³: must be > 0"),
        ("metal_heat_capacity_j_per_k", 0.0, "must be > 0"),
        ("decay_heat_w", -5.0, "decay_heat_w = -5.0 W: must be >= 0"),
        ("surge_mixing_time_s", 0.0, "surge_mixing_time_s"),
        ("valve_step", 2.0, "valve_step = 2.0: must be in (0, 1]"),
        ("rcp_heat_w", math.nan, "not a finite number"),
        ("rcp_heat_w", math.inf, "not a finite number"),
        ("vct_pressure_kgcm2", 30.0, "must exceed vct_pressure_kgcm2"),
    ],
)
def test_impossible_values_fail_at_construction(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("]", r"\]")):
        PlantParams(**{field: value})


def test_wrong_types_fail() -> None:
    with pytest.raises(TypeError, match="backup_heaters_on"):
        PlantParams(backup_heaters_on=1)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="rcp_heat_w"):
        PlantParams(rcp_heat_w="15e6")  # type: ignore[arg-type]


def test_toml_round_trip(tmp_path: Path) -> None:
    p = PlantParams().replace(decay_heat_w=4e6, backup_heaters_on=False)
    path = tmp_path / "plant.toml"
    path.write_text(p.to_toml())
    assert PlantParams.from_toml(path) == p


def test_toml_unknown_key_is_named(tmp_path: Path) -> None:
    path = tmp_path / "plant.toml"
    path.write_text("[plant]\npzr_volume = 37.0\n")
    with pytest.raises(ValueError, match="pzr_volume"):
        PlantParams.from_toml(path)


def test_replace_rejects_unknown_fields() -> None:
    with pytest.raises(ValueError, match="nonsense"):
        PlantParams().replace(nonsense=1.0)


def test_batch_holds_different_parameters() -> None:
    weak = PlantParams(rcp_heat_w=5e6)
    plant = Plant(2, params=[PlantParams(), weak])
    plant.reset(
        level_pct=50.0, pressure_kgcm2=26.0, temperature_c=80.0, devices=[0.5, 0.5, 0.5, 0.0, 0.3]
    )
    plant.step([0.5, 0.5, 0.5, 0.0, 0.3], seconds=1800)
    assert plant.params[1] == weak
    assert plant.temperature_c[0] > plant.temperature_c[1] + 5.0
    single = Plant(1, params=weak)
    single.reset(
        level_pct=50.0, pressure_kgcm2=26.0, temperature_c=80.0, devices=[0.5, 0.5, 0.5, 0.0, 0.3]
    )
    single.step([0.5, 0.5, 0.5, 0.0, 0.3], seconds=1800)
    assert single.temperature_c[0] == plant.temperature_c[1]


def test_wrong_number_of_params_is_refused() -> None:
    with pytest.raises(ValueError, match="need 3 PlantParams"):
        Plant(3, params=[PlantParams(), PlantParams()])


def test_the_kernel_matrix_has_a_column_for_every_field_in_si_units() -> None:
    from dataclasses import fields

    from npprl.plant import params as pp

    names = [f.name for f in fields(PlantParams)]
    assert [n for n in names if n not in pp.PARAM_COLUMNS] == ["backup_heaters_on"]
    base = PlantParams()
    row = pp.params_matrix([base, base.replace(backup_heaters_on=False)])
    assert row[0, pp.K_QBACKUP] == base.heater_backup_w and row[1, pp.K_QBACKUP] == 0.0
    assert row[0, pp.K_PREF] == base.letdown_ref_pressure_kgcm2 * pp.KGCM2_TO_PA
    assert row[0, pp.K_STAGED] == 1.0
    assert row[0, pp.K_VPZR] == base.pzr_volume_m3
