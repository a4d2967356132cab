"""Step convergence, mass and energy closure, and robustness under arbitrary setpoints."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from npprl.plant import SNAPSHOTS, Plant
from tests.plant.helpers import TABLE_PARAMS

CORNERS = np.array(list(itertools.product([0.0, 1.0], repeat=5)))


def _ten_minutes(substeps: int) -> tuple[np.ndarray, ...]:
    n = len(CORNERS)
    plant = Plant(3 * n, substeps=substeps)
    plant.reset(level_pct=np.repeat([90.0, 50.0, 30.0], n), pressure_kgcm2=26.0, temperature_c=80.0)
    for _ in range(10):
        plant.step(np.tile(CORNERS, (3, 1)), seconds=60)
    return plant.pressure_kgcm2, plant.level_pct, plant.temperature_c, plant.valid


@pytest.mark.parametrize("fine", [2, 4])
def test_halving_the_step_changes_ten_minutes_by_under_a_tenth_of_a_percent(fine: int) -> None:
    """Every paper snapshot, every extreme device setting (all 32 corners)."""
    coarse = _ten_minutes(fine // 2)
    refined = _ten_minutes(fine)
    assert (coarse[3] == refined[3]).all()  # the same plants leave validity
    ok = coarse[3]
    assert ok.sum() >= 0.8 * ok.size
    for a, b in zip(coarse[:3], refined[:3], strict=True):
        assert np.max(np.abs(a[ok] / b[ok] - 1.0)) < 1e-3


def test_state_at_reset_is_exactly_the_requested_one() -> None:
    plant = Plant(3)
    plant.reset(level_pct=[90.0, 50.0, 30.0], pressure_kgcm2=[24.6, 26.0, 28.1], temperature_c=80.0)
    np.testing.assert_allclose(plant.level_pct, [90.0, 50.0, 30.0], rtol=1e-12)
    np.testing.assert_allclose(plant.pressure_kgcm2, [24.6, 26.0, 28.1], rtol=1e-12)
    np.testing.assert_allclose(plant.temperature_c, 80.0, rtol=1e-12)


def test_first_minute_holds_no_start_up_transient() -> None:
    """Holding the snapshot devices, the first second moves pressure by 1/60 of the first
    minute (a steady natural drift), not by a jump; worst at the 90% snapshot."""
    plant = Plant(3, seed=3)
    plant.reset_snapshot(list(SNAPSHOTS))
    p0, v0 = plant.pressure_kgcm2, plant.level_pct
    hold = plant.devices
    plant.step(hold, seconds=1)
    dp1, dv1 = plant.pressure_kgcm2 - p0, plant.level_pct - v0
    plant.step(hold, seconds=59)
    dp60, dv60 = plant.pressure_kgcm2 - p0, plant.level_pct - v0
    assert np.all(np.abs(dp1) <= 2.0 * np.abs(dp60) / 60.0 + 1e-3)
    assert np.all(np.abs(dv1) <= 2.0 * np.abs(dv60) / 60.0 + 1e-3)


def test_first_minute_drift_with_balanced_valves_is_small() -> None:
    """Charging and letdown at 50%, heaters at 50%, spray shut: the natural drift is under
    1 kg/cm² and 0.3% level in the first minute at every snapshot."""
    plant = Plant(3)
    plant.reset(level_pct=[90.0, 50.0, 30.0], pressure_kgcm2=26.0, temperature_c=80.0)
    plant.step(plant.devices, seconds=60)
    assert np.all(np.abs(plant.pressure_kgcm2 - 26.0) < 1.0)
    assert np.all(np.abs(plant.level_pct - [90.0, 50.0, 30.0]) < 0.3)


def _closure(plant: Plant, inv0: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    inv = plant.inventory()
    mass_err = inv["mass_kg"] - inv0["mass_kg"] - (inv["mass_in_kg"] - inv["mass_out_kg"])
    energy_err = inv["energy_j"] - inv0["energy_j"] - (inv["energy_in_j"] - inv["energy_out_j"])
    throughput = inv["energy_in_j"] + inv["energy_out_j"]
    return np.abs(mass_err) / inv["mass_kg"], np.abs(energy_err) / throughput


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mass_and_energy_close_over_random_six_hour_episodes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plant = Plant(6, seed=seed)
    plant.reset_snapshot(list(SNAPSHOTS) * 2)
    inv0 = plant.inventory()
    lived = np.zeros(6)
    for _ in range(360):
        sp = rng.uniform(0.0, 1.0, (6, 5))
        sp[:, 1] = np.clip(sp[:, 0] + rng.normal(0.05, 0.1, 6), 0, 1)  # keep level roughly
        plant.step(sp, seconds=60)
        lived += plant.valid
    assert lived.max() >= 60  # at least one plant ran an hour or more
    mass_err, energy_err = _closure(plant, inv0)
    assert np.all(mass_err < 1e-6), mass_err
    assert np.all(energy_err < 1e-6), energy_err


def test_closure_holds_through_insurge_outsurge_and_mixing() -> None:
    """Heat up with the spray shut to its bypass (insurge fills the surge region: open spray
    recirculates more than the expansion pushes in), then cool down with full spray
    (outsurge drains it). Backup banks always on, so that the heater-off pressure holds."""
    plant = Plant(2, params=TABLE_PARAMS)
    plant.reset(level_pct=[50.0, 30.0], pressure_kgcm2=26.0, temperature_c=80.0)
    inv0 = plant.inventory()
    heated = np.zeros(2)
    for _ in range(90):
        plant.step([0.5, 0.4, 0.0, 0.0, 0.0], seconds=60)
        heated = np.maximum(heated, plant.surge_mass_kg)
    assert np.all(heated > 1000.0)
    for _ in range(90):
        plant.step([0.5, 0.4, 0.0, 1.0, 1.0], seconds=60)
    assert np.all(plant.surge_mass_kg < 0.5 * heated)  # drained by outsurge and mixing
    assert plant.valid.all()
    mass_err, energy_err = _closure(plant, inv0)
    assert np.all(mass_err < 1e-9) and np.all(energy_err < 1e-9)


setpoint_sequences = st.lists(
    st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=5, max_size=5),
    min_size=1,
    max_size=24,
)


@settings(max_examples=40, deadline=None)
@given(sequence=setpoint_sequences, hold_minutes=st.integers(1, 30))
def test_never_nan_or_inf_for_six_hours_at_every_snapshot(
    sequence: list[list[float]], hold_minutes: int
) -> None:
    """Any admissible setpoint sequence, each held ``hold_minutes``, repeated to 6 h."""
    plant = Plant(3, seed=0)
    plant.reset_snapshot(list(SNAPSHOTS))
    elapsed = 0
    i = 0
    while elapsed < 21_600:
        seconds = min(hold_minutes * 60, 21_600 - elapsed)
        plant.step(np.array(sequence[i % len(sequence)]), seconds=seconds)
        elapsed += seconds
        i += 1
        for value in (
            plant.pressure_kgcm2,
            plant.level_pct,
            plant.temperature_c,
            plant.devices,
            plant.heatup_rate_c_per_h,
        ):
            assert np.isfinite(value).all()
    # a plant that left the model's validity stopped inside the model's ranges
    assert np.all((plant.pressure_kgcm2 >= 1.0) & (plant.pressure_kgcm2 <= 100.0))
    assert np.all((plant.level_pct > 0.0) & (plant.level_pct < 100.0))
    assert np.all(plant.time_s[plant.valid] == 21_600)


def test_a_cache_compiled_from_other_sources_is_dropped(tmp_path: Path) -> None:
    """Numba checks only kernel.py's timestamp; the kernel also compiles params.py's column
    numbers and water.py's functions in, so a digest of the three guards the cache."""
    from npprl.plant.kernel import drop_stale_cache

    names = ["kernel._substep-214.py311.1.nbc", "kernel.advance-390.py311.nbi"]
    other = tmp_path / "report.x-1.py311.nbi"  # not the kernel's: never touched
    for name in [*names, "water.lookup-93.py311.nbi"]:
        (tmp_path / name).write_bytes(b"stale")
    other.write_bytes(b"keep")
    assert drop_stale_cache(tmp_path)  # no digest yet: a cache of unknown sources
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [other.name, "npprl-kernel-sources.sha256"]
    )
    (tmp_path / names[0]).write_bytes(b"fresh")  # compiled from these sources
    assert not drop_stale_cache(tmp_path)
    assert (tmp_path / names[0]).read_bytes() == b"fresh"
    (tmp_path / "npprl-kernel-sources.sha256").write_text("0" * 64)  # sources changed
    assert drop_stale_cache(tmp_path) and not (tmp_path / names[0]).exists()
