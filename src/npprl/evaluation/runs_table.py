"""Training runs side by side on the evaluation suites, next to the PI and the shipped agent.

    make evaluate CONTROLLER=RUN EVAL_OUT=RUN/evaluation        # per run, first
    npprl evaluate --controller RUN --suite S --shield --json RUN/evaluation/S-shield.json
    python -m npprl.evaluation.runs_table RUN [RUN ...] [--results docs/results.json]

Prints one markdown table: per suite, each run's success, violations and device travel per
episode (``RUN/evaluation/SUITE.json``; a second row for ``SUITE-shield.json`` where it
exists), and the same for the tuned PI and the shipped agent from ``docs/results.json``; then
each run's own validation and test (best validation, the last validation, test success).
Only reads JSON and CSV files; a missing cell is shown as a dash.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

from npprl.evaluation.suites import SUITES

BASELINES = ("PI", "agent (SAC+HER)")


def _metrics(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    data: dict[str, Any] = json.loads(path.read_text())
    metrics: dict[str, Any] = data.get("metrics", data)
    return metrics


def cell(metrics: dict[str, Any] | None) -> str:
    """'success, violations, travel' of one evaluation's metrics."""
    if metrics is None:
        return "—"
    travel = metrics["device_travel_mean"]
    total = travel["total"] if isinstance(travel, dict) else travel
    return f"{metrics['success_rate']:.0%}, {metrics['violation_rate']:.0%}, {total:.1f}"


def table(runs: list[Path], results: Path) -> str:
    baseline = json.loads(results.read_text())["metrics"] if results.exists() else {}
    names = [r.name for r in runs]
    head = ["suite", *BASELINES, *names]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for suite in SUITES:
        for shield in (False, True):
            files = [r / "evaluation" / f"{suite}{'-shield' if shield else ''}.json" for r in runs]
            if shield and not any(f.exists() for f in files):
                continue
            base = ["—" if shield else cell(baseline.get(b, {}).get(suite)) for b in BASELINES]
            label = f"{suite} + shield" if shield else suite
            row = [label, *base, *(cell(_metrics(f)) for f in files)]
            lines.append("| " + " | ".join(row) + " |")
    lines += ["", "| run | best validation (at) | last validation | test success, violations |"]
    lines.append("|---|---|---|---|")
    for run in runs:
        lines.append(f"| {run.name} | {_own(run)} |")
    return "\n".join(lines)


def _own(run: Path) -> str:
    try:
        evaluation = json.loads((run / "eval.json").read_text())
        with (run / "validation.csv").open() as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, ValueError):
        return "— | — | —"
    best = evaluation.get("best_validation_success")
    at = evaluation["actor"]["timesteps"]
    last = float(rows[-1]["success_rate"]) if rows else float("nan")
    test = evaluation["test"]
    best_text = "—" if best is None else f"{best:.0%} ({at:,})"
    return f"{best_text} | {last:.0%} | {test['success_rate']:.0%}, {test['violation_rate']:.0%}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--results", type=Path, default=Path("docs/results.json"))
    args = parser.parse_args(argv)
    missing = [str(r) for r in args.runs if not r.is_dir()]
    if missing:
        parser.error(f"not a run folder: {', '.join(missing)}")
    print(table(args.runs, args.results))


if __name__ == "__main__":
    main()
