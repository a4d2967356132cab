"""The exported actor: onnxruntime gives the torch actor's actions, without torch."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from npprl import ENV_ID, cli
from npprl.agents import load_pretrained
from npprl.agents.onnx_export import max_difference, to_onnx
from npprl.agents.pretrained import pretrained_dir
from npprl.deploy import OnnxPolicy, load_onnx, load_onnx_pretrained
from npprl.envs.vector import HeatupVectorEnv
from tests.tolerances import ACTION_ATOL


def test_cli_export_matches_torch_within_1e_5(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "deploy" / "actor.onnx"
    assert cli.main(["export", "pretrained", "--onnx", str(out)]) == 0
    assert "max |difference|" in capsys.readouterr().out
    agent, runtime = load_pretrained(), load_onnx(out)
    assert runtime.card == agent.card and runtime.observe_devices
    env = HeatupVectorEnv(num_envs=16, **agent.card.env_kwargs)
    obs, _ = env.reset(seed=123)
    rng = np.random.default_rng(0)
    for _ in range(40):  # states the agent reaches, and states it would not (random actions)
        ours, theirs = agent.predict(obs)[0], runtime.predict(obs)[0]
        assert theirs.shape == (16, 5) and theirs.dtype == np.float32
        np.testing.assert_allclose(theirs, ours, rtol=0, atol=ACTION_ATOL)
        single = runtime.predict({k: v[3] for k, v in obs.items()})[0]
        assert single.shape == (5,)
        np.testing.assert_allclose(single, ours[3], rtol=0, atol=ACTION_ATOL)
        obs, *_ = env.step(np.where(rng.random((16, 1)) < 0.5, ours, rng.uniform(-1, 1, (16, 5))))


def test_the_shipped_onnx_files_are_the_shipped_actors() -> None:
    for name in ("fast", "fast-0.5", "fast-0.4"):
        runtime = load_onnx_pretrained(name)
        assert max_difference(load_pretrained(name), runtime.path, envs=4, steps=20) < ACTION_ATOL
    # built from the weights, deterministically: the shipped file is what export writes today
    shipped = (pretrained_dir() / "actor.onnx").read_bytes()
    assert to_onnx(load_pretrained()).SerializeToString() == shipped


def test_deploy_runs_without_torch(tmp_path: Path) -> None:
    script = (
        "import sys\n"
        "for blocked in ('torch', 'stable_baselines3'):\n"
        "    sys.modules[blocked] = None  # any import of them fails\n"
        "from npprl.deploy import load_onnx_pretrained\n"
        "agent = load_onnx_pretrained()\n"
        "env = agent.make_env()\n"
        "obs, _ = env.reset(seed=0, options={'initial_condition': 'paper-90'})\n"
        "for _ in range(30):\n"
        "    action, _ = agent.predict(obs)\n"
        "    obs, reward, terminated, truncated, info = env.step(action)\n"
        "print('ok', action.shape, info['violation'])\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("ok (5,)")


def test_each_agent_builds_the_environment_it_needs() -> None:
    for agent in (load_pretrained(), load_onnx_pretrained()):
        obs, _ = agent.make_env().reset(seed=0)
        action, _ = agent.predict(obs)
        assert action.shape == (5,)
        plain, _ = gym.make(ENV_ID).reset(seed=0)  # 8 features: says what to do instead
        with pytest.raises(ValueError, match=r"make_env\(\)"):
            agent.predict(plain)
    with pytest.raises(ValueError, match="deterministic"):
        load_onnx_pretrained().predict(obs, deterministic=False)


def test_a_foreign_file_is_refused_by_name(tmp_path: Path) -> None:
    for content in (b"", b"not onnx at all", (pretrained_dir() / "actor.onnx").read_bytes()[:500]):
        bad = tmp_path / "bad.onnx"
        bad.write_bytes(content)
        with pytest.raises(ValueError, match=r"bad\.onnx: not an actor written by npprl export"):
            OnnxPolicy(bad)
    with pytest.raises(FileNotFoundError):
        OnnxPolicy(tmp_path / "missing.onnx")
