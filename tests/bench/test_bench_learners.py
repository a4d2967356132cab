"""The learners benchmark: each cell in its own process, a learner that cannot run the task
reported with its reason, the fused critic the same function as SB3's, and a competing
process that ends by itself."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch as th

from npprl.bench import learners
from npprl.bench.train import time_to
from tests.tolerances import CRITIC_SCALE_RTOL


@pytest.mark.timeout(300)
def test_side_by_side_cells_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "learners.json"
    learners.main(
        [
            "--learners",
            "sb3-sac",
            "sb3-contrib-crossq",
            "--threads",
            "1",
            "--contention",
            "off",
            "--updates",
            "3",
            "--steps",
            "32",
            "--json",
            str(out),
        ]
    )
    text = capsys.readouterr().out
    assert text.startswith("# npprl learners benchmark")
    cells = json.loads(out.read_text())["cells"]
    sac = next(c for c in cells if c["learner"] == "sb3-sac")
    assert sac["updates_per_s"] > 0 and sac["env_steps_per_s"] > 0, sac
    assert sac["threads"] == 1 and sac["contention"] == "off"
    # sb3-contrib's CrossQ concatenates observations as tensors: Dict observations (HER)
    # fail, and the cell says so instead of stopping the benchmark
    crossq = next(c for c in cells if c["learner"] == "sb3-contrib-crossq")
    assert crossq.get("skipped"), crossq


def test_fused_critic_is_sb3s_critic() -> None:
    """Same initial weights, same Q-values: a speed variant, not another learner."""
    th.manual_seed(0)
    model = learners.build("sb3-sac-fused")
    critic = model.policy.critic
    assert critic.q_networks == [] and len(critic.weights) == 3
    th.manual_seed(0)
    reference = learners.build("sb3-sac").policy.critic
    obs = {
        k: th.as_tensor(np.stack([space.sample() for _ in range(7)]))
        for k, space in model.observation_space.spaces.items()
    }
    actions = th.rand(7, 5) * 2 - 1
    for fused, plain in zip(critic(obs, actions), reference(obs, actions), strict=True):
        assert fused.shape == plain.shape == (7, 1)
        scale = float(plain.detach().abs().max())
        np.testing.assert_allclose(
            fused.detach(), plain.detach(), rtol=0, atol=CRITIC_SCALE_RTOL * scale
        )


def test_competitor_ends_by_itself() -> None:
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", learners.COMPETITOR, "1"])
    assert proc.wait(timeout=30) == 0
    assert time.monotonic() - start < 30


def test_time_to_reads_validation(tmp_path: Path) -> None:
    (tmp_path / "validation.csv").write_text(
        "timesteps,wall_s,success_rate\n40000,300.0,0.5\n80000,600.0,0.93\n"
        "120000,900.0,0.9666666666666667\n"
    )
    assert time_to(tmp_path, 0.9) == (600.0, 80000)
    assert time_to(tmp_path, 0.97) == (900.0, 120000)
    assert time_to(tmp_path, 0.99) is None  # 29 of 30 is 97%, not 99%


def test_bad_numbers_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        learners.main(["--updates", "0"])
    assert "--updates = 0" in capsys.readouterr().err
