"""The training CLI end to end, in subprocesses: tiny runs of a few seconds."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.agents.conftest import TINY, files, npprl_cli


@pytest.mark.slow
def test_tiny_run_writes_the_whole_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = npprl_cli("train", "--preset", "fast", "--seed", "0", "--out", str(out), *TINY)
    assert result.returncode == 0, result.stderr
    written = files(out)
    for name in (
        "config.toml",
        "progress.csv",
        "validation.csv",
        "checkpoints/last.zip",
        "checkpoints/best.zip",
        "checkpoints/state.json",
        "model.zip",
        "actor/actor.pt",
        "actor/actor.json",
        "eval.json",
    ):
        assert name in written, name
    assert any(name.startswith("tensorboard/") for name in written)
    summary = json.loads(result.stdout)
    assert summary["timesteps"] == 1600 and summary["episodes"] == 3.0
    evaluation = json.loads((out / "eval.json").read_text())
    assert set(evaluation["test"]) >= {"success_rate", "violation_rate", "mean_return"}
    header = (out / "progress.csv").read_text().splitlines()[0].split(",")
    assert header[6:11] == ["survival", "pressure", "level", "temperature", "constraint"]
    # the run's HTML report, self-contained
    report = npprl_cli("report", str(out))
    assert report.returncode == 0, report.stderr
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 3 and 'src="http' not in page
    # refusing to overwrite a run by accident
    again = npprl_cli("train", "--out", str(out), *TINY)
    assert again.returncode == 2 and "not empty" in again.stderr


@pytest.mark.slow
def test_resume_continues_from_the_saved_step_count(tmp_path: Path) -> None:
    out = tmp_path / "run"
    first = npprl_cli("train", "--out", str(out), *TINY)
    assert first.returncode == 0, first.stderr
    rows = len((out / "progress.csv").read_text().splitlines())
    tiny = list(TINY)
    tiny[tiny.index("1600")] = "2400"
    second = npprl_cli("train", "--out", str(out), "--resume", *tiny)
    assert second.returncode == 0, second.stderr
    state = json.loads((out / "checkpoints" / "state.json").read_text())
    assert state["timesteps"] == 2400
    assert len((out / "progress.csv").read_text().splitlines()) > rows  # appended
    mismatched = npprl_cli("train", "--out", str(out), "--resume", *tiny, "--set", "tau=0.5")
    assert mismatched.returncode == 2 and "different preset" in mismatched.stderr


@pytest.mark.slow
def test_ctrl_c_saves_and_exits_cleanly(tmp_path: Path) -> None:
    out = tmp_path / "run"
    tiny = list(TINY)
    tiny[tiny.index("1600")] = "200000"
    proc = subprocess.Popen(
        [sys.executable, "-m", "npprl.cli", "train", "--out", str(out), *tiny],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 240
    while not (out / "checkpoints" / "last.zip").exists() and time.time() < deadline:
        time.sleep(0.5)
    assert (out / "checkpoints" / "last.zip").exists()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "continue with --resume" in stdout
    state = json.loads((out / "checkpoints" / "state.json").read_text())
    assert state["buffer_saved"] and (out / "checkpoints" / "replay_buffer.pkl").exists()
    assert 800 <= state["timesteps"] < 200000


def test_bad_cli_input_is_refused(tmp_path: Path) -> None:
    result = npprl_cli("train", "--out", str(tmp_path / "r"), "--set", "gama=0.9")
    assert result.returncode == 2 and "unknown preset field(s) ['gama']" in result.stderr
    result = npprl_cli("train", "--out", str(tmp_path / "r"), "--set", "gamma=2.0")
    assert result.returncode == 2 and "gamma" in result.stderr
    result = npprl_cli("train", "--out", str(tmp_path / "r"), "--resume")
    assert result.returncode == 2 and "no checkpoint" in result.stderr
