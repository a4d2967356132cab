"""Helpers of the training tests: the tiny run's flags, the CLI in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

TINY = [
    "--timesteps",
    "1600",
    "--n-envs",
    "4",
    "--learning-starts",
    "1500",
    "--gradient-steps",
    "1",
    "--buffer-size",
    "4000",
    "--eval-every-steps",
    "800",
    "--eval-episodes",
    "3",
    "--test-episodes",
    "3",
    "--no-progress",
    "--threads",
    "1",
]


def npprl_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "-m", "npprl.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        check=False,
    )


def files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}
