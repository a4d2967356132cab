"""The tabulated properties against IAPWS-IF97 straight from the library."""

from __future__ import annotations

import numpy as np
import pytest

from npprl.plant import KGCM2_TO_PA, water


def test_liquid_tables_match_library_at_random_points(rng: np.random.Generator) -> None:
    for t in rng.uniform(10.0, 330.0, 200):
        assert water.liquid_internal_energy(t) == pytest.approx(
            water.library("U", temperature_c=t, quality=0.0), rel=1e-3
        )
        assert water.liquid_volume(t) == pytest.approx(
            1.0 / water.library("D", temperature_c=t, quality=0.0), rel=1e-3
        )


def test_saturation_tables_match_library_at_random_points(rng: np.random.Generator) -> None:
    for p_kg in rng.uniform(1.0, 100.0, 200):
        p = p_kg * KGCM2_TO_PA
        assert water.saturation_temperature_c(p) + 273.15 == pytest.approx(
            water.library("T", pressure_pa=p, quality=1.0), rel=1e-3
        )
        assert water.vapor_volume(p) == pytest.approx(
            1.0 / water.library("D", pressure_pa=p, quality=1.0), rel=1e-3
        )
        assert water.vapor_internal_energy(p) == pytest.approx(
            water.library("U", pressure_pa=p, quality=1.0), rel=1e-3
        )


def test_interpolation_error_is_far_inside_the_tolerance(rng: np.random.Generator) -> None:
    # 0.1% is the requirement; the grids are fine enough to give about 1e-5.
    t = rng.uniform(10.0, 330.0, 100)
    lib = np.array([water.library("U", temperature_c=x, quality=0.0) for x in t])
    assert np.max(np.abs(water.liquid_internal_energy(t) / lib - 1.0)) < 2e-5


def test_known_reference_values() -> None:
    # IAPWS-IF97 verification-grade values: T_sat at 1 atm and at 26 kg/cm².
    assert water.saturation_temperature_c(101_325.0) == pytest.approx(99.97, abs=0.02)
    assert water.saturation_temperature_c(26.0 * KGCM2_TO_PA) == pytest.approx(225.0, abs=0.05)
    assert 1.0 / water.liquid_volume(80.0) == pytest.approx(971.8, abs=0.1)


@pytest.mark.parametrize("t_c", [80.0, 120.0, 176.0, 220.0])
@pytest.mark.parametrize("p_kgcm2", [26.0, 35.0, 45.0])
def test_liquid_compressibility_neglect_is_small(t_c: float, p_kgcm2: float) -> None:
    """The model's liquid is saturated liquid at its temperature. Against compressed liquid at
    the plant's pressures the density is within 0.3% and the internal energy within 0.35%
    (an offset worth about 0.25 K)."""
    d_rho, d_u = water.liquid_compression_error(t_c, p_kgcm2 * KGCM2_TO_PA)
    assert abs(d_rho) < 3e-3
    assert abs(d_u) < 3.5e-3


@pytest.mark.parametrize("p_kgcm2", [26.0, 45.0])
def test_heat_up_energy_matches_compressed_liquid(p_kgcm2: float) -> None:
    """What the dynamics use are differences: the heat to take water from 80 to 176 °C agrees
    with compressed liquid within 0.3% (0.1% at 26 kg/cm²)."""
    p = p_kgcm2 * KGCM2_TO_PA
    model = water.liquid_internal_energy(176.0) - water.liquid_internal_energy(80.0)
    lib = water.library("U", temperature_c=176.0, pressure_pa=p) - water.library(
        "U", temperature_c=80.0, pressure_pa=p
    )
    assert model == pytest.approx(lib, rel=3e-3)


def test_tables_are_cached_and_read_only() -> None:
    assert water.tables() is water.tables()
    with pytest.raises(ValueError):
        water.tables().liquid[0, 0] = 0.0
