"""``npprl evaluate --shield``: the JSON gains the shield's statistics."""

from __future__ import annotations

import json
from pathlib import Path

from npprl.evaluation.run import evaluate
from tests.agents.helpers import npprl_cli


def test_evaluate_with_the_shield_reports_its_interventions() -> None:
    result = evaluate("random", "tech-spec", 1, seed=0, shield=True)
    sh = result["shield"]
    assert result["metrics"]["violation_rate"] == 0.0
    assert sh["decisions"] == 360 and 0 < sh["interventions"] <= 360
    assert sh["intervention_rate"] == sh["interventions"] / sh["decisions"]
    assert sum(sh["interventions_by_limit"].values()) == sh["interventions"]
    assert 0.0 < sh["mean_setpoint_change"] <= 1.0
    assert "shield" not in evaluate("hold", "cooldown-b", 1, seed=0)


def test_evaluate_cli_shield_flag(tmp_path: Path) -> None:
    out = tmp_path / "e.json"
    run = npprl_cli(
        "evaluate", "--controller", "pi", "--suite", "cooldown-b", "--episodes", "1",
        "--shield", "--json", str(out),
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "shield" in run.stdout
    assert json.loads(out.read_text())["shield"]["decisions"] == 360
