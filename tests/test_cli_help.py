"""The CLI's help names every choice the code accepts."""

from __future__ import annotations

import re

import pytest

from npprl import cli
from npprl.evaluation.controllers import NAMES


def test_evaluate_help_names_every_controller(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["evaluate", "--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    listed = text.rpartition("--controller CONTROLLER")[2].partition("--suite")[0]
    for name in (*NAMES, "pretrained:NAME"):
        assert re.search(rf"(?<![\w:]){re.escape(name)}(?![\w:])", listed), name
