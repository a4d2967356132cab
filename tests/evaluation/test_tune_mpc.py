"""MPC cost trials run on the tuning seeds and report what the docs quote."""

from __future__ import annotations

import json

import pytest
from scripts import tune_mpc

from npprl.evaluation import suites
from npprl.protocol import TUNING_SEED


def test_a_trial_reports_success_failures_and_travel(capsys: pytest.CaptureFixture[str]) -> None:
    tune_mpc.main(["--suites", "cooldown-b", "--episodes", "1", "--edge", "2"])
    row = json.loads(capsys.readouterr().out.strip())
    assert row["suite"] == "cooldown-b" and row["episodes"] == 1
    assert 0 <= row["success"] <= 1 and row["travel"] > 0
    first = TUNING_SEED + 100_000 * suites.SUITES.index("cooldown-b")
    assert set(row["failed"]) <= {first}


def test_bad_arguments_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        tune_mpc.main(["--edge", "-1"])
    assert "--edge -1.0" in capsys.readouterr().err
