from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from npprl.envs import OperatingRecord, scenarios
from npprl.envs.core import TRACE_COLUMNS
from tests.envs.helpers import make


def test_record_keeps_every_plant_second_and_changes_nothing(tmp_path: Path) -> None:
    plain, recorded = make(), OperatingRecord(make())
    plain.reset(seed=2)
    recorded.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1, 1, 5)
        o1, r1, *_ = plain.step(a)
        o2, r2, *_, i2 = recorded.step(a)
        assert o1["achieved_goal"].tobytes() == o2["achieved_goal"].tobytes() and r1 == r2
    rec = recorded.record
    assert rec.shape == (5 * 60 + 1, len(TRACE_COLUMNS))
    np.testing.assert_array_equal(rec[:, 0], np.arange(301))
    last = dict(zip(TRACE_COLUMNS, rec[-1], strict=True))
    assert last["pressure_kgcm2"] == i2["pressure_kgcm2"]
    assert last["charging"] == i2["devices"]["charging"]
    assert sum(last[f"reward_{t}"] for t in i2["reward_terms"]) == pytest.approx(r2)
    path = recorded.save(tmp_path / "episode.csv")
    with path.open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == TRACE_COLUMNS and len(rows) == 302
    assert float(rows[-1][1]) == pytest.approx(i2["pressure_kgcm2"], rel=1e-12)
    import pyarrow.parquet as pq

    table = pq.read_table(recorded.save(tmp_path / "episode.parquet"))
    assert tuple(table.column_names) == TRACE_COLUMNS
    np.testing.assert_array_equal(table.column("level_pct").to_numpy(), rec[:, 2])
    recorded.reset(seed=3)
    assert recorded.record.shape[0] == 1
    with pytest.raises(ValueError, match=r"\.csv or \.parquet"):
        recorded.save(tmp_path / "episode.txt")


@pytest.mark.parametrize("name", sorted(scenarios.SCENARIOS))
def test_every_scenario_starts(name: str) -> None:
    env = make()
    options = scenarios.get(name).options(np.random.default_rng(0))
    _, info = env.reset(seed=0, options=options)
    assert info["violation"] is None
    env.step(np.zeros(5))


def test_cooldown_scenarios() -> None:
    env = make()
    _, a = env.reset(seed=0, options=scenarios.get("cooldown-a").options(np.random.default_rng()))
    assert (a["pressure_kgcm2"], a["level_pct"], a["temperature_c"]) == pytest.approx(
        (33.0, 80.0, 160.0)
    )
    assert a["target"] == {"pressure_kgcm2": 25.0, "level_pct": 50.0, "temperature_c": 100.0}
    _, b = env.reset(seed=0, options=scenarios.get("cooldown-b").options(np.random.default_rng()))
    assert b["target"] == {"pressure_kgcm2": 25.0, "level_pct": 80.0, "temperature_c": 160.0}


def test_table1_targets_are_the_final_condition() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        t = scenarios.get("table1").options(rng)["target"]
        assert 30.0 <= t["pressure_kgcm2"] <= 45.0 and t["level_pct"] == 50.0
        assert 171.0 <= t["temperature_c"] <= 176.0


def test_target_steps_change_every_two_hours() -> None:
    env = make()
    options = scenarios.get("target-steps").options(np.random.default_rng(1))
    # a steady plant held still lives through the schedule; the targets are what we check
    options["initial_condition"] = {
        "pressure_kgcm2": 30.0,
        "level_pct": 50.0,
        "temperature_c": 120.0,
        "steady": True,
    }
    _, info = env.reset(seed=0, options=options)
    hold = 2.0 * np.array(list(info["devices"].values())) - 1.0
    targets = {0.0: info["target"]}
    for _ in range(240):
        _, _, terminated, _, info = env.step(hold)
        assert not terminated
        targets[info["time_s"]] = info["target"]
    assert targets[7140.0] == targets[0.0]
    assert targets[7200.0] == options["target_schedule"][0][1] == targets[14_340.0]
    assert targets[14_400.0] == options["target_schedule"][1][1]
    assert targets[0.0] != targets[7200.0] != targets[14_400.0]


def test_unknown_scenario_lists_the_names() -> None:
    with pytest.raises(ValueError, match="cooldown-a"):
        scenarios.get("warmup")
