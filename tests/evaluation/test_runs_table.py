"""The runs-side-by-side table reads what npprl evaluate and npprl train wrote."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from npprl import cli
from npprl.evaluation.runs_table import main, table


def test_table_shows_each_runs_cells_and_dashes_for_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "my-run"
    out = run / "evaluation" / "cooldown-b.json"
    assert cli.main(["evaluate", "--controller", "pi", "--suite", "cooldown-b",
                     "--episodes", "2", "--json", str(out)]) == 0  # fmt: skip
    metrics = json.loads(out.read_text())["metrics"]
    capsys.readouterr()
    text = table([run], tmp_path / "no-results.json")
    row = next(line for line in text.splitlines() if line.startswith("| cooldown-b |"))
    travel = metrics["device_travel_mean"]["total"]
    assert row.endswith(f"| {metrics['success_rate']:.0%}, 0%, {travel:.1f} |")
    assert "| table1 | — | — | — |" in text  # nothing evaluated, nothing invented
    assert "+ shield" not in text  # no shielded file, no shielded row
    assert "| my-run | — | — | — |" in text  # no eval.json: a dash, not a crash
    with pytest.raises(SystemExit):
        main([str(tmp_path / "missing")])
    assert "not a run folder" in capsys.readouterr().err
