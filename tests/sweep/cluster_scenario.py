"""A two-node Ray cluster on loopback, a tiny sweep on it, and one trial's worker killed
mid-trial; run by tests/sweep/test_cluster.py inside private network and PID namespaces
(``npprl.sweep.isolate``), so the cluster listens on loopback only and ends with this script.

    python tests/sweep/cluster_scenario.py OUT   -> prints one JSON line
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PORT = 6391
TINY = [
    "--n-envs",
    "2",
    "--timesteps",
    "1400",
    "--learning-starts",
    "730",
    "--eval-every-steps",
    "700",
    "--eval-episodes",
    "2",
    "--test-episodes",
    "2",
    "--buffer-size",
    "5000",
]
"""A few hundred learning steps per trial (HER needs finished 360-step episodes first)."""
DEADLINE_S = 900.0


def ray(*args: str) -> None:
    ray_bin = Path(sys.executable).with_name("ray")
    done = subprocess.run([str(ray_bin), *args], capture_output=True, text=True, timeout=120)
    if done.returncode != 0:  # say why: a bare CalledProcessError hides ray's own message
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-15:])
        raise SystemExit(f"ray {' '.join(args)}: exit {done.returncode}\n{tail}")


def attempts(out: Path) -> dict[str, list[dict[str, object]]]:
    found = {}
    for path in (out / "trials").glob("*.json"):
        try:
            found[path.stem] = json.loads(path.read_text())["attempts"]
        except (OSError, ValueError, KeyError):
            continue  # being written
    return found


def main() -> None:
    out = Path(sys.argv[1])
    start = time.monotonic()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "OMP_NUM_THREADS": "1"}
    os.environ.update(env)
    common = ["--num-cpus=1", "--disable-usage-stats", "--node-ip-address=127.0.0.1"]
    # its own session folder (short: Ray's socket paths must fit 107 bytes), never /tmp/ray,
    # where another test's Ray may have left its session
    temp = Path(tempfile.mkdtemp(prefix="npprl-ray-", dir="/tmp"))
    ray("start", "--head", f"--port={PORT}", "--include-dashboard=false", f"--temp-dir={temp}",
        *common)  # fmt: skip
    ray("start", f"--address=127.0.0.1:{PORT}", *common)  # the second node
    sweep = subprocess.Popen(
        [
            *(sys.executable, "-m", "npprl.cli", "sweep"),
            *("--address", f"127.0.0.1:{PORT}", "--seeds", "0-1", "--her", "future,off"),
            *("--out", str(out), "--checkpoint-every-min", "0.05", "--max-failures", "3"),
            *TINY,
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    killed: str | None = None
    while sweep.poll() is None and time.monotonic() - start < DEADLINE_S:
        time.sleep(0.5)
        if killed is not None:
            continue
        for name, tried in attempts(out).items():
            # a whole checkpoint: state.json is the last file a checkpoint writes (a kill
            # between last.pt and it leaves a partial one, which the retry starts over)
            saved = out / "runs" / name / "checkpoints" / "state.json"
            if tried and tried[-1].get("status") == "started" and saved.is_file():
                os.kill(int(tried[-1]["pid"]), signal.SIGKILL)  # type: ignore[call-overload]
                killed = name
                break
    if sweep.poll() is None:
        sweep.kill()
    _, err = sweep.communicate(timeout=60)
    ray("stop", "--force")
    shutil.rmtree(temp, ignore_errors=True)
    runs = {
        name: sorted(p.name for p in (out / "runs" / name).iterdir())
        for name in attempts(out)
        if (out / "runs" / name).is_dir()
    }
    print(
        json.dumps(
            {
                "returncode": sweep.returncode,
                "killed": killed,
                "attempts": attempts(out),
                "runs": runs,
                "stderr_tail": err.strip().splitlines()[-5:],
                "wall_s": time.monotonic() - start,
            }
        )
    )


if __name__ == "__main__":
    main()
