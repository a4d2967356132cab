"""Sweeps on real Ray: a two-node cluster on loopback with a worker killed mid-trial, and a
local sweep interrupted (Ctrl-C) then resumed. Both run inside private network and PID
namespaces (``npprl.sweep.isolate``): Ray listens on loopback only, and every process it
starts ends with the test's."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the sweep extra (pip install -e '.[sweep]')")

from npprl.sweep import isolate

from .cluster_scenario import TINY, attempts

HERE = Path(__file__).parent
WRAP = isolate.command(["true"])
needs_namespaces = pytest.mark.skipif(
    WRAP is None, reason="no user/network namespaces here (unshare -rn)"
)
ENV = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "OMP_NUM_THREADS": "1"}
RUN_FILES = {"actor", "checkpoints", "config.toml", "eval.json", "model.zip", "progress.csv"}


@needs_namespaces
@pytest.mark.timeout(1200)
def test_two_node_cluster_survives_a_killed_worker(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    cmd = isolate.command([sys.executable, str(HERE / "cluster_scenario.py"), str(out)])
    assert cmd is not None
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=1100, env=ENV)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["returncode"] == 0, result["stderr_tail"]
    assert result["killed"], "no trial was caught mid-run"
    assert len(result["attempts"]) == 4
    for name, tried in result["attempts"].items():
        assert tried[-1]["status"] == "finished", (name, tried)
        assert set(result["runs"][name]) >= RUN_FILES, (name, result["runs"][name])
    killed = result["attempts"][result["killed"]]
    assert len(killed) >= 2  # Tune retried it ...
    assert killed[1]["from_checkpoint"] is True  # ... from its last checkpoint
    assert killed[0]["pid"] != killed[1]["pid"]


def _sweep(out: Path, *extra: str) -> list[str]:
    cpus = str(os.cpu_count() or 1)  # one trial at a time
    longer = [*TINY, "--timesteps", "2500"]  # argparse: the last --timesteps counts
    return [
        *(sys.executable, "-m", "npprl.cli", "sweep", "--seeds", "0-2", "--out", str(out)),
        *("--cpus-per-trial", cpus, "--checkpoint-every-min", "0.05", *longer, *extra),
    ]


def _pid_namespace(outer: int) -> str | None:
    """The PID namespace of the sweep that ``npprl sweep`` (process ``outer``) runs through
    unshare."""
    unshare = isolate.namespace_init(outer)  # the same /proc children lookup, one level up
    init = None if unshare is None else isolate.namespace_init(unshare)
    try:
        return None if init is None else os.readlink(f"/proc/{init}/ns/pid")
    except OSError:
        return None


def _processes_in(namespace: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and os.readlink(entry / "ns" / "pid") == namespace:
                found.append(int(entry.name))
        except OSError:
            continue  # ended meanwhile
    return found


@needs_namespaces
@pytest.mark.timeout(1200)
@pytest.mark.parametrize("stop", ["ctrl-c", "sigterm"])
def test_resume_after_a_stop_finishes_only_the_unfinished(tmp_path: Path, stop: str) -> None:
    """Stopped by Ctrl-C (SIGINT to the terminal's whole group) or by SIGTERM to the npprl
    process alone (``kill PID``, a scheduler): the sweep inside the namespaces stops as it
    does at Ctrl-C, nothing of it is left running, and ``--resume`` trains only the rest."""
    out = tmp_path / "sweep"
    namespace = None
    log = (tmp_path / "first.log").open("w")
    proc = subprocess.Popen(
        _sweep(out), env=ENV, start_new_session=True, stdout=log, stderr=subprocess.STDOUT
    )
    deadline = time.monotonic() + 900
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
            tried = attempts(out)
            done = [n for n, a in tried.items() if a[-1].get("status") == "finished"]
            running = [
                n
                for n, a in tried.items()
                if a[-1].get("status") == "started"
                and (out / "runs" / n / "checkpoints" / "last.pt").is_file()
            ]
            if done and running:
                namespace = _pid_namespace(proc.pid)
                if stop == "ctrl-c":
                    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C at a terminal
                else:
                    os.kill(proc.pid, signal.SIGTERM)  # this process only
                break
        proc.wait(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)
        log.close()
    first_log = (tmp_path / "first.log").read_text()
    assert proc.returncode == 1, first_log[-2000:]  # stopped, not killed
    assert "continue with --resume" in first_log, first_log[-2000:]
    assert namespace is not None
    assert _processes_in(namespace) == []  # the kernel ended the sweep's every process
    finished = {n for n in attempts(out) if (out / "runs" / n / "eval.json").is_file()}
    assert finished and len(finished) < 3, finished
    stamps = {n: (out / "runs" / n / "eval.json").stat().st_mtime_ns for n in finished}
    before = attempts(out)
    # (a short trial may also have finished while the sweep was stopping: it is in finished)
    stopped = [
        n
        for n in before
        if n not in finished and (out / "runs" / n / "checkpoints" / "last.pt").is_file()
    ]

    again = subprocess.run(
        _sweep(out, "--resume"), env=ENV, capture_output=True, text=True, timeout=900
    )
    assert again.returncode == 0, again.stderr[-2000:]
    after = attempts(out)
    assert len(after) == 3
    for name in finished:  # not trained again
        assert (out / "runs" / name / "eval.json").stat().st_mtime_ns == stamps[name]
        assert after[name] == before[name]
    for name in set(after) - finished:
        assert after[name][-1]["status"] == "finished"
        assert (out / "runs" / name / "eval.json").is_file()
    for name in stopped:  # stopped after a checkpoint: the resume goes on from it
        assert after[name][-1]["from_checkpoint"] is True, (name, after[name])


def test_a_resume_with_other_options_is_refused(tmp_path: Path) -> None:
    from npprl.cli import main

    out = tmp_path / "sweep"
    from npprl.sweep import plan as plans

    plan = plans.SweepPlan("fast", (0, 1), {"base": {}}, 100, 1)
    plans.save_plan(out, plan, ["npprl", "sweep"])
    assert main(["sweep", "--seeds", "0-2", "--out", str(out), "--resume"]) == 2
    assert main(["sweep", "--seeds", "0-1", "--out", str(out)]) == 2  # not empty


def test_bad_sweep_flags_name_the_value(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from npprl.cli import main

    assert main(["sweep", "--seeds", "9-1", "--out", str(tmp_path / "s")]) == 2
    assert "--seeds '9-1'" in capsys.readouterr().err
    assert main(["sweep", "--grid", "gamma=2", "--out", str(tmp_path / "s")]) == 2
    assert "gamma" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()  # nothing written
