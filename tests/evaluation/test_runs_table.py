"""The runs-side-by-side table reads what npprl evaluate and npprl train wrote."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from scripts.runs_table import main, table

from npprl import cli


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
    timed = table([run], tmp_path / "no-results.json", time=True)
    row = next(line for line in timed.splitlines() if line.startswith("| cooldown-b |"))
    minutes = metrics["median_time_to_reach_s"]["all"] / 60
    assert row.endswith(f"| {metrics['success_rate']:.0%}, 0%, {travel:.1f}, {minutes:.0f} min |")
    with pytest.raises(SystemExit):
        main([str(tmp_path / "missing")])
    assert "not a run folder" in capsys.readouterr().err
    damaged = tmp_path / "results.json"
    damaged.write_text('{"metrics": ')
    with pytest.raises(SystemExit):
        main([str(run), "--results", str(damaged)])
    assert f"--results {damaged}: not a results file of npprl" in capsys.readouterr().err
    assert damaged.read_text() == '{"metrics": '  # read, never rewritten


def _fake_run(
    root: Path,
    name: str,
    success: dict[str, float],
    best: float,
    last: float,
    travel: float = 1.0,
) -> Path:
    run = root / name
    (run / "evaluation").mkdir(parents=True)
    for suite, rate in success.items():
        metrics = {"success_rate": rate, "violation_rate": 0.0, "device_travel_mean": travel}
        (run / "evaluation" / f"{suite}.json").write_text(json.dumps({"metrics": metrics}))
    test = {"success_rate": last, "violation_rate": 0.0}
    evaluation = {"best_validation_success": best, "actor": {"timesteps": 10}, "test": test}
    (run / "eval.json").write_text(json.dumps(evaluation))
    (run / "validation.csv").write_text(f"timesteps,success_rate\n5,{best}\n10,{last}\n")
    return run


def test_iqm_over_runs_is_rliables_with_the_worst_run_and_the_validation_gap(
    tmp_path: Path,
) -> None:
    pytest.importorskip("rliable")
    from scripts.runs_table import iqm_table

    from npprl.evaluation.suites import SUITES

    rates = [0.2, 0.6, 0.7, 0.8, 1.0]  # IQM of five runs: the middle three, weighted
    travels = [9.0, 1.0, 3.0, 2.0, 4.0]
    runs = [
        _fake_run(tmp_path, f"s{k}", dict.fromkeys(SUITES, r), 1.0, 1.0 - k / 100, travels[k])
        for k, r in enumerate(rates)
    ]
    results = tmp_path / "results.json"
    pi = {"success_rate": 1.0, "violation_rate": 0.0, "device_travel_mean": {"total": 2.0}}
    results.write_text(json.dumps({"metrics": {"PI": {"table1": pi}}}))
    text = iqm_table(runs, reps=200, results=results)
    row = next(line for line in text.splitlines() if line.startswith("| table1 |"))
    # rliable's IQM (a trimmed mean over the runs' middle half)
    import numpy as np
    from rliable import metrics

    expected = metrics.aggregate_iqm(np.array(rates)[:, None])
    assert row.startswith(f"| table1 | {expected:.1%} [")
    assert row.endswith(f"| {np.mean(rates):.1%} | 20% |")
    assert "s4 -4%" in text and "(worst -4%)" in text
    moved = metrics.aggregate_iqm(np.array(travels)[:, None])
    rows = [line for line in text.splitlines() if line.startswith("| table1 |")]
    assert rows[1].startswith(f"| table1 | {moved:.1f} [")
    assert rows[1].endswith(f"| {moved / 2.0:.1f}x | 3.0 | 9.0 |")  # median 3, most 9
    cooldown = [line for line in text.splitlines() if line.startswith("| cooldown-a |")][1]
    assert cooldown.endswith("| — | 3.0 | 9.0 |")  # no PI travel for it: no ratio
    (runs[0] / "evaluation" / "tech-spec.json").unlink()
    with pytest.raises(ValueError, match="missing: s0/tech-spec"):
        iqm_table(runs)


def test_runs_are_labelled_and_the_table_fills_a_documents_section(tmp_path: Path) -> None:
    runs = [_fake_run(tmp_path, f"run{k}", {"table1": 0.5 + k / 4}, 1.0, 0.9) for k in (0, 1)]
    doc = tmp_path / "doc.md"
    doc.write_text("before\n<!-- begin:runs -->\nSTALE\n<!-- end:runs -->\nafter\n")
    main([*map(str, runs), "--names", "seed 0", "**seed 1**", "--fill", f"{doc}:runs",
          "--results", str(tmp_path / "none.json")])  # fmt: skip
    text = doc.read_text()
    assert text.startswith("before\n<!-- begin:runs -->\n| suite | PI |") and "STALE" not in text
    assert "| seed 0 | **seed 1** |" in text and text.endswith("<!-- end:runs -->\nafter\n")
    assert "| table1 | — | — | 50%, 0%, 1.0 | 75%, 0%, 1.0 |" in text
    with pytest.raises(SystemExit):
        main([*map(str, runs), "--names", "one"])
    with pytest.raises(SystemExit):
        main([str(runs[0]), "--fill", f"{doc}:missing-section"])


def test_another_evaluation_folder_of_the_same_runs_is_read_by_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--evaluation FOLDER``: the same runs evaluated another way (e.g. with a command
    filter) side by side with their own validation; a path instead of a name is refused."""
    run = _fake_run(tmp_path, "run0", {"table1": 0.5}, 1.0, 0.9, travel=8.0)
    (run / "evaluation-gain0.5").mkdir()
    metrics = {"success_rate": 0.75, "violation_rate": 0.0, "device_travel_mean": 3.0}
    (run / "evaluation-gain0.5" / "table1.json").write_text(json.dumps({"metrics": metrics}))
    none = str(tmp_path / "none.json")
    main([str(run), "--results", none])
    assert "| table1 | — | — | 50%, 0%, 8.0 |" in capsys.readouterr().out
    main([str(run), "--results", none, "--evaluation", "evaluation-gain0.5"])
    out = capsys.readouterr().out
    assert "| table1 | — | — | 75%, 0%, 3.0 |" in out and "| run0 | 100% (10) | 90% |" in out
    for bad in ("../elsewhere", "."):
        with pytest.raises(SystemExit):
            main([str(run), "--evaluation", bad])
        assert "a folder name inside each run" in capsys.readouterr().err
