"""The scripts behind docs/results.md and docs/safety.md: which cells they run again, which
they keep, and what the tables show (the evaluations themselves are faked here; they are
tested in test_shielded_evaluation.py and the suites' tests)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from scripts import results, safety


def _fake_evaluate(calls: list[tuple[str, str, int, bool]]) -> Any:
    def evaluate(
        controller: str, suite: str, n: int, seed: int, shield: bool = False
    ) -> dict[str, Any]:
        calls.append((controller, suite, n, shield))
        success = 0.5 if controller == "random" else 1.0
        out: dict[str, Any] = {
            "controller": controller,
            "suite": suite,
            "seed": seed,
            "heatup_rate_limit_c_per_h": None,
            "sensor_sigma": None,
            "metrics": {"episodes": n, "success_rate": success, "violation_rate": 0.0},
            "episodes": [
                {"seed": seed + k, "success": k % 2 == 0 or success == 1.0} for k in range(n)
            ],
        }
        if shield:
            out["shield"] = {
                "intervention_rate": 0.25,
                "interventions_by_limit": {"pt_low": 3},
                "mean_setpoint_change": 0.1,
                "no_safe_candidate": 1,
            }
        return out

    return evaluate


def _doc(tmp_path: Path) -> Path:
    doc = tmp_path / "safety.md"
    doc.write_text(
        "before\n<!-- begin:shield-results -->\nold\n<!-- end:shield-results -->\nafter\n"
    )
    return doc


def test_safety_runs_the_chosen_cells_and_keeps_the_others(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[tuple[str, str, int, bool]] = []
    monkeypatch.setattr(safety, "evaluate", _fake_evaluate(calls))
    doc = _doc(tmp_path)
    safety.main(["--episodes", "4", "--out", str(tmp_path), "--controllers", "pretrained",
                 "--suites", "table1"])  # fmt: skip
    assert calls == [("pretrained", "table1", 4, True), ("pretrained", "table1", 4, False)]
    safety.main(["--episodes", "4", "--out", str(tmp_path), "--controllers", "random",
                 "--suites", "table1"])  # fmt: skip
    assert calls[2:] == [("random", "table1", 4, True)]  # the agent's cells were kept
    cells = json.loads((tmp_path / safety.FILE).read_text())
    assert list(cells) == ["random-table1", "pretrained-table1", "pretrained-table1-raw"]
    assert cells["random-table1"]["failed_seeds"] == [20_000_001, 20_000_003]
    assert "shield" not in cells["pretrained-table1-raw"]
    text = doc.read_text()
    assert text.startswith("before\n") and text.endswith("after\n") and "old" not in text
    rows = [r for r in text.splitlines() if r.startswith("| random") or r.startswith("| agent")]
    assert rows[0].startswith("| random | table1 | 4 | 50% | 0 | 25.0% | pt_low 3 |")
    assert rows[1].endswith("| 1 | 100% (viol. 0%) |")  # the agent's success without shield
    # another episode count: nothing of the 4-episode run is kept
    safety.main(["--episodes", "2", "--out", str(tmp_path), "--controllers", "pi",
                 "--suites", "table1"])  # fmt: skip
    assert list(json.loads((tmp_path / safety.FILE).read_text())) == ["pi-table1"]


def test_safety_merges_the_files_of_two_processes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(safety, "evaluate", _fake_evaluate([]))
    a, b, out = tmp_path / "a", tmp_path / "b", tmp_path / "out"
    safety.main(["--episodes", "2", "--out", str(a), "--controllers", "pi", "--suites", "table1"])
    safety.main(["--episodes", "2", "--out", str(b), "--controllers", "random",
                 "--suites", "table1"])  # fmt: skip
    _doc(out.mkdir() or out)
    safety.main(["--episodes", "2", "--out", str(out), "--merge",
                 str(a / safety.FILE), str(b / safety.FILE)])  # fmt: skip
    assert list(json.loads((out / safety.FILE).read_text())) == ["random-table1", "pi-table1"]
    assert "| PI | table1 | 2 |" in (out / "safety.md").read_text()


def test_safety_refuses_a_bad_episode_count(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        safety.main(["--episodes", "0"])
    assert "--episodes 0: must be >= 1" in capsys.readouterr().err


def _metrics(success: float) -> dict[str, Any]:
    return {
        "success_rate": success,
        "success_ci95": [success - 0.1, success],
        "violation_rate": 0.0,
        "objective_met_rate": {"pressure": 1.0, "level": 1.0, "temperature": success},
        "median_time_to_reach_s": {"all": 3600.0},
        "violations": {"pt_low": 0.0},
        "device_travel_mean": {"total": 2.0},
        "return_mean": -100.0,
    }


def test_results_keep_cells_of_the_same_run_only(tmp_path: Path) -> None:
    path = tmp_path / "results.json"
    cells = {"MPC": {"table1": _metrics(0.9)}, "PI": {"table1": _metrics(1.0)}}
    results._write(path, 100, cells)
    assert list(json.loads(path.read_text())["metrics"]) == ["PI", "MPC"]  # table order
    assert results._kept(path, 100) == {"PI": cells["PI"], "MPC": cells["MPC"]}
    assert results._kept(path, 30) == {}
    assert results._kept(tmp_path / "missing.json", 100) == {}


def test_results_table_shows_the_suites_every_controller_has(tmp_path: Path) -> None:
    cells = {
        "PI": {"table1": _metrics(1.0), "cooldown-a": _metrics(1.0)},
        "MPC": {"table1": _metrics(0.9)},
    }
    text = results.tables(cells)
    header = text.splitlines()[0]
    assert header == "| suite | PI | MPC |"
    assert "| table1 | 100% [90%–100%], viol. 0% | 90% [80%–90%], viol. 0% |" in text
    assert "| cooldown-a |" not in text.split("\n\n")[0]  # MPC has no cooldown-a yet


def test_a_damaged_results_file_is_refused_and_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name, main in ((safety.FILE, safety.main), ("results.json", results.main)):
        damaged = tmp_path / name
        damaged.write_text('{"cells": ')
        with pytest.raises(SystemExit):
            main(["--episodes", "2", "--out", str(tmp_path)])
        assert f"{damaged}: not JSON" in capsys.readouterr().err
        assert damaged.read_text() == '{"cells": '  # nothing lost
    (tmp_path / safety.FILE).write_text("[1, 2]")
    with pytest.raises(SystemExit):
        safety.main(["--episodes", "2", "--out", str(tmp_path)])
    assert "a JSON list, not an object" in capsys.readouterr().err
