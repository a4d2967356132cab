from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from npprl.envs.rollout import Episode
from npprl.evaluation.metrics import aggregate, wilson_interval
from npprl.evaluation.run import SCHEMA, evaluate
from tests.agents.helpers import npprl_cli


def _episode(
    seed: int,
    success: bool,
    violation: str | None,
    p: float,
    first: float | None,
    travel: float,
    ret: float,
) -> Episode:
    target = {"pressure_kgcm2": 30.0, "level_pct": 50.0, "temperature_c": 150.0}
    met = {"pressure": abs(p - 30.0) < 1.0, "level": success, "temperature": success}
    info = {
        "pressure_kgcm2": p,
        "level_pct": 50.0 if success else 40.0,
        "temperature_c": 150.0 if success else 140.0,
        "target": target,
        "objectives_met": met,
        "is_success": success,
        "violation": violation,
    }
    return Episode(
        seed,
        360 if violation is None else 100,
        ret,
        {},
        info,
        {"pressure": first, "level": first, "temperature": None, "all": None},
        20.0 + seed,
        {"charging": travel, "letdown": 0.0, "heater": 0.0, "rhr_hx_discharge": 0.0, "spray": 0.0},
    )


def test_wilson_interval_known_values() -> None:
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(90, 100) == pytest.approx((0.8256, 0.9448), abs=1e-4)
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="n = 0"):
        wilson_interval(0, 0)


def test_aggregate_on_hand_made_episodes() -> None:
    eps = [
        _episode(0, True, None, 30.2, 600.0, 2.0, 9000.0),
        _episode(1, True, None, 29.5, 1200.0, 4.0, 8000.0),
        _episode(2, False, "pt_low", 16.0, None, 6.0, 100.0),
        _episode(3, False, None, 33.0, 1800.0, 0.0, 3000.0),
    ]
    m = aggregate(eps)
    assert m["episodes"] == 4 and m["success_rate"] == 0.5
    assert m["violation_rate"] == 0.25 and m["violations"]["pt_low"] == 0.25
    assert m["violations"]["level_low"] == 0.0
    assert m["objective_met_rate"]["pressure"] == 0.5
    assert m["reached_rate"]["pressure"] == 0.75
    assert m["median_time_to_reach_s"]["pressure"] == 1200.0
    assert m["median_time_to_reach_s"]["temperature"] is None
    assert m["final_abs_deviation_median"]["pressure"] == pytest.approx(
        np.median([0.2, 0.5, 14.0, 3.0])
    )
    assert m["max_heatup_rate_c_per_h"] == 23.0
    assert m["device_travel_mean"]["charging"] == 3.0 and m["device_travel_mean"]["total"] == 3.0
    assert m["return_mean"] == pytest.approx(5025.0)


def test_evaluation_json_follows_the_schema(tmp_path: Path) -> None:
    result = evaluate("hold", "cooldown-b", 3, seed=5, records=tmp_path / "rec")
    assert result["schema"] == SCHEMA
    assert set(result) == {
        "schema",
        "npprl",
        "controller",
        "suite",
        "seed",
        "sensor_sigma",
        "heatup_rate_limit_c_per_h",
        "metrics",
        "episodes",
    }
    assert set(result["metrics"]) == {
        "episodes",
        "success_rate",
        "success_ci95",
        "violation_rate",
        "violations",
        "objective_met_rate",
        "reached_rate",
        "median_time_to_reach_s",
        "final_abs_deviation_median",
        "max_heatup_rate_c_per_h",
        "device_travel_mean",
        "return_mean",
        "return_std",
        "steps_mean",
    }
    assert len(result["episodes"]) == 3
    json.dumps(result)  # serialisable
    records = sorted((tmp_path / "rec").glob("*.csv"))
    assert len(records) == 3
    lines = records[0].read_text().splitlines()
    assert len(lines) == 1 + 1 + 60 * result["episodes"][0]["steps"]


def test_hold_keeps_the_devices_still() -> None:
    result = evaluate("hold", "cooldown-b", 2, seed=0)
    assert result["metrics"]["device_travel_mean"]["total"] < 1e-6  # float32 actions


def test_evaluate_cli_and_its_errors(tmp_path: Path) -> None:
    ok = npprl_cli(
        "evaluate",
        "--controller",
        "random",
        "--suite",
        "table1",
        "--episodes",
        "2",
        "--json",
        str(tmp_path / "e.json"),
    )
    assert ok.returncode == 0, ok.stderr
    assert "success" in ok.stdout and (tmp_path / "e.json").exists()
    bad = npprl_cli("evaluate", "--suite", "nowhere", "--episodes", "2")
    assert bad.returncode == 2 and "unknown suite 'nowhere'" in bad.stderr
    bad = npprl_cli("evaluate", "--controller", str(tmp_path), "--episodes", "2")
    assert bad.returncode == 2 and "actor.json" in bad.stderr
