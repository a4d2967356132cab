"""The public API: shapes, broadcasting, errors for bad input, determinism, save/restore."""

from __future__ import annotations

import numpy as np
import pytest

from npprl.plant import DEFAULT_DEVICES, DEVICES, SNAPSHOTS, Plant, PlantParams, Violation
from npprl.plant.plant import PAPER_PRESSURE_RANGE_KGCM2
from tests.plant.helpers import TABLE_PARAMS


def test_issue_example() -> None:
    plant = Plant(n_plants=3, params=PlantParams(), seed=0)
    plant.reset(level_pct=[90, 50, 30], pressure_kgcm2=26.0, temperature_c=80.0, devices=None)
    plant.step(np.full((3, 5), 0.5), seconds=60)
    for a in (plant.pressure_kgcm2, plant.level_pct, plant.temperature_c):
        assert a.shape == (3,) and a.dtype == np.float64
    assert plant.devices.shape == (3, 5)
    assert plant.valid.dtype == np.bool_ and plant.valid.all()
    assert plant.time_s.tolist() == [60.0, 60.0, 60.0]


def test_device_order_is_the_authors() -> None:
    assert DEVICES == ("charging", "letdown", "heater", "rhr_hx_discharge", "spray")


def test_charging_and_letdown_move_in_toggle_steps_others_follow() -> None:
    plant = Plant(1)
    plant.reset(level_pct=50, pressure_kgcm2=26, temperature_c=80, devices=[0, 0, 0, 0, 0])
    plant.step([1.0, 0.1, 0.7, 0.4, 0.2], seconds=1)
    np.testing.assert_allclose(plant.devices[0], [0.0376, 0.0376, 0.7, 0.4, 0.2])
    plant.step([1.0, 0.1, 0.7, 0.4, 0.2], seconds=59)
    dev = plant.devices[0]
    assert dev[0] == pytest.approx(26 * 0.0376)  # 0.9776: within one step of 1.0, holds
    assert abs(dev[1] - 0.1) < 0.0376 and dev[1] == pytest.approx(2 * 0.0376)


def test_stroke_rate_limit_is_a_parameter() -> None:
    plant = Plant(1, params=PlantParams(direct_device_rate_per_s=0.01))
    plant.reset(level_pct=50, pressure_kgcm2=26, temperature_c=80, devices=[0.5] * 5)
    plant.step([0.5, 0.5, 1.0, 0.0, 0.5], seconds=10)
    np.testing.assert_allclose(plant.devices[0, 2:4], [0.6, 0.4])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_setpoint_names_device_and_plant(bad: float) -> None:
    plant = Plant(3)
    before = plant.get_state()
    sp = np.full((3, 5), 0.5)
    sp[2, 4] = bad
    with pytest.raises(ValueError, match=r"spray of plant 2 is .*inf|spray of plant 2 is nan"):
        plant.step(sp)
    np.testing.assert_array_equal(plant.get_state().rows, before.rows)  # nothing lost


def test_out_of_range_setpoints_are_clipped_and_counted() -> None:
    plant = Plant(2)
    plant.step([[1.5, 0.5, -0.2, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5, 0.5]], seconds=1)
    assert plant.clip_count.tolist() == [[1, 0, 1, 0, 0], [0, 0, 0, 0, 0]]
    assert plant.setpoints[0, 0] == 1.0 and plant.setpoints[0, 2] == 0.0


def test_wrong_shapes_and_seconds_are_refused() -> None:
    plant = Plant(2)
    with pytest.raises(ValueError, match=r"setpoints of shape \(3, 5\)"):
        plant.step(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="seconds = 0"):
        plant.step(np.zeros(5), seconds=0)
    with pytest.raises(ValueError, match=r"seconds = 1\.5"):
        plant.step(np.zeros(5), seconds=1.5)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"level_pct": 120.0}, r"level_pct = 120.0 for plant 0: allowed range"),
        ({"pressure_kgcm2": -3.0}, r"pressure_kgcm2 = -3.0 for plant 0"),
        ({"temperature_c": float("nan")}, "temperature_c = nan"),
        ({"temperature_c": 240.0}, "at or above saturation"),
        ({"devices": [0.5, 0.5, 1.2, 0.5, 0.5]}, "heater position 1.2 for plant 0"),
        ({"devices": [0.5, 0.5]}, r"devices of shape \(2,\)"),
    ],
)
def test_bad_reset_values_are_refused_with_the_range(kwargs: dict, message: str) -> None:
    state = {"level_pct": 50.0, "pressure_kgcm2": 26.0, "temperature_c": 80.0} | kwargs
    plant = Plant(1)
    with pytest.raises(ValueError, match=message):
        plant.reset(**state)


def test_bad_construction_is_refused() -> None:
    with pytest.raises(ValueError, match="n_plants = 0"):
        Plant(0)
    with pytest.raises(ValueError, match="substeps = 0"):
        Plant(1, substeps=0)


def test_same_seed_same_episode_bit_for_bit() -> None:
    def episode(seed: int) -> np.ndarray:
        plant = Plant(3, seed=seed)
        plant.reset_snapshot(list(SNAPSHOTS))
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(60):
            plant.step(rng.uniform(0, 1, (3, 5)), seconds=60)
            out.append(
                np.concatenate(
                    [
                        plant.pressure_kgcm2,
                        plant.level_pct,
                        plant.temperature_c,
                        plant.devices.ravel(),
                    ]
                )
            )
        return np.array(out)

    a, b = episode(7), episode(7)
    assert a.tobytes() == b.tobytes()
    assert episode(8).tobytes() != a.tobytes()


def test_batch_equals_single_plants() -> None:
    rng = np.random.default_rng(0)
    sp = rng.uniform(0.2, 0.8, (30, 3, 5))
    batch = Plant(3)
    batch.reset(level_pct=[90, 50, 30], pressure_kgcm2=26.0, temperature_c=80.0)
    singles = [Plant(1) for _ in range(3)]
    for s, level in zip(singles, [90, 50, 30], strict=True):
        s.reset(level_pct=level, pressure_kgcm2=26.0, temperature_c=80.0)
    for a in sp:
        batch.step(a, seconds=60)
        for i, s in enumerate(singles):
            s.step(a[i], seconds=60)
    for i, s in enumerate(singles):
        assert s.pressure_kgcm2[0] == batch.pressure_kgcm2[i]
        assert s.level_pct[0] == batch.level_pct[i]


def test_paper_snapshots() -> None:
    plant = Plant(300, seed=0)
    plant.reset_snapshot([list(SNAPSHOTS)[i % 3] for i in range(300)])
    np.testing.assert_allclose(plant.level_pct, np.tile([90.0, 50.0, 30.0], 100))
    assert np.all(plant.temperature_c == 80.0)
    lo, hi = PAPER_PRESSURE_RANGE_KGCM2
    assert plant.pressure_kgcm2.min() >= lo and plant.pressure_kgcm2.max() <= hi
    dev = plant.devices
    assert np.all(dev[:, 2:] == DEFAULT_DEVICES[2:])
    assert dev[:, :2].std() > 0.2  # charging and letdown at random
    with pytest.raises(ValueError, match="paper-70"):
        plant.reset_snapshot("paper-70", indices=[0])


def test_partial_reset_leaves_the_others() -> None:
    plant = Plant(3)
    plant.step(np.full(5, 0.5), seconds=120)
    before = plant.pressure_kgcm2
    plant.reset(level_pct=40.0, pressure_kgcm2=30.0, temperature_c=100.0, indices=[1])
    assert plant.pressure_kgcm2[1] == pytest.approx(30.0)
    assert plant.pressure_kgcm2[0] == before[0] and plant.pressure_kgcm2[2] == before[2]
    assert plant.time_s.tolist() == [120.0, 0.0, 120.0]


def test_leaving_validity_is_flagged_and_frozen_never_nan() -> None:
    plant = Plant(2)
    plant.reset(level_pct=[95.0, 50.0], pressure_kgcm2=26.0, temperature_c=80.0)
    fill = [[1.0, 0.0, 0.5, 0.0, 0.0], [0.5, 0.5, 0.5, 0.5, 0.3]]
    plant.step(fill, seconds=1800)
    assert plant.valid.tolist() == [False, True]
    # the steam space is compressed past the tables' pressure just before it would vanish
    assert plant.invalid_reason[0] in ("pzr_solid", "pressure_out_of_range")
    assert plant.invalid_reason[1] is None
    frozen = plant.get_state().rows[0].copy()
    plant.step(fill, seconds=600)
    np.testing.assert_array_equal(plant.get_state().rows[0], frozen)
    assert plant.time_s[0] < 1800 and plant.time_s[1] == 2400
    assert plant.violation[0] == Violation.LEVEL_HIGH
    assert np.isfinite(plant.level_pct).all()


@pytest.mark.parametrize(
    ("p", "v", "t"),
    [(33.0, 80.0, 160.0), (30.0, 60.0, 120.0), (25.0, 50.0, 100.0), (40.0, 35.0, 175.0)],
)
def test_settle_holds_a_steady_state(p: float, v: float, t: float) -> None:
    plant = Plant(1)
    result = plant.settle(pressure_kgcm2=p, level_pct=v, temperature_c=t)
    assert result.feasible[0]
    plant.step(result.devices[0], seconds=3600)
    assert plant.pressure_kgcm2[0] == pytest.approx(p, abs=0.05)
    assert plant.level_pct[0] == pytest.approx(v, abs=0.1)
    assert plant.temperature_c[0] == pytest.approx(t, abs=0.05)


def test_settle_says_80_c_cannot_be_held() -> None:
    """At 80 °C the RHR Hx removes at most 0.29 MW/K x 45 K = 13 MW, less than the RCP and
    decay heat (17 MW): the start of the heat-up is not a steady state, and settle says so."""
    plant = Plant(1)
    result = plant.settle(pressure_kgcm2=26.0, level_pct=50.0, temperature_c=80.0)
    assert not result.feasible[0]
    assert result.devices[0, 3] == 1.0


def test_settle_reports_infeasible_states() -> None:
    plant = Plant(1, params=PlantParams(rhr_ua_w_per_k=1e3))  # RHR too weak to hold 80 °C
    result = plant.settle(pressure_kgcm2=26.0, level_pct=50.0, temperature_c=80.0)
    assert not result.feasible[0]
    assert np.all((result.devices >= 0.0) & (result.devices <= 1.0))


def test_heatup_rate_over_the_last_hour() -> None:
    """Read each minute through the public API for 2.5 h: within the first hour the rate is
    the rise since reset per hour elapsed, after it the rise over the last 60 minutes."""
    plant = Plant(1, params=TABLE_PARAMS)
    plant.reset(level_pct=30.0, pressure_kgcm2=26.0, temperature_c=80.0)
    assert plant.heatup_rate_c_per_h[0] == 0.0
    assert plant.temperature_rise_last_hour_c[0] == 0.0
    dev = [0.5, 0.5, 0.5, 0.0, 0.5]
    temperature = [80.0]  # by minute
    for minute in range(1, 151):
        plant.step(dev, seconds=60)
        temperature.append(plant.temperature_c[0])
        rise = temperature[minute] - temperature[max(minute - 60, 0)]
        assert plant.temperature_rise_last_hour_c[0] == pytest.approx(rise, rel=1e-9), minute
        rate = rise / (min(minute, 60) / 60.0)
        assert plant.heatup_rate_c_per_h[0] == pytest.approx(rate, rel=1e-9), minute
    assert 20.0 < plant.heatup_rate_c_per_h[0] < 55.0


def test_get_and_set_state_round_trip() -> None:
    plant = Plant(2, seed=1)
    plant.step(np.full(5, 0.6), seconds=300)
    saved = plant.get_state()
    plant.step(np.full(5, 0.6), seconds=300)
    after = plant.pressure_kgcm2
    plant.set_state(saved)
    plant.step(np.full(5, 0.6), seconds=300)
    assert plant.pressure_kgcm2.tobytes() == after.tobytes()
