"""The agent shipped in the package."""

from __future__ import annotations

import numpy as np
import torch as th

from npprl.agents import load_pretrained
from npprl.agents.pretrained import pretrained_card, pretrained_dir
from npprl.agents.vec_env import SB3HeatupVecEnv
from npprl.envs.rollout import run_episodes, summarize

SEEDS = [30_000_000 + k for k in range(12)]


def test_weights_load_without_unpickling() -> None:
    state = th.load(pretrained_dir() / "actor.pt", map_location="cpu", weights_only=True)
    assert all(isinstance(v, th.Tensor) for v in state.values())
    assert (pretrained_dir() / "actor.pt").stat().st_size < 1_000_000


def test_card_says_how_it_was_made() -> None:
    card = pretrained_card()
    # a run of npprl train, or a trial of npprl sweep (the same run folder)
    assert card["command"].startswith(("npprl train --preset fast", "npprl sweep trial"))
    assert isinstance(card["seed"], int)
    assert card["preset"]["name"] == "fast"
    assert 0.0 <= card["test"]["success_rate"] <= 1.0
    assert card["train_wall_s"] > 0


def test_predict_single_and_batched() -> None:
    agent = load_pretrained()
    env = SB3HeatupVecEnv(num_envs=3, **agent.card.env_kwargs)
    obs = env.reset()
    batched, _ = agent.predict(obs, deterministic=True)
    single, _ = agent.predict({k: v[1] for k, v in obs.items()}, deterministic=True)
    assert batched.shape == (3, 5) and single.shape == (5,)
    np.testing.assert_array_equal(single, batched[1])  # each row acts alone (npprl.inference)
    assert np.all(np.abs(batched) <= 1.0)


def test_beats_a_random_policy_by_a_wide_margin() -> None:
    agent = load_pretrained()
    rng = np.random.default_rng(0)
    trained = summarize(run_episodes(lambda o: agent.predict(o)[0], SEEDS, **agent.card.env_kwargs))
    random = summarize(
        run_episodes(
            lambda o: rng.uniform(-1, 1, (len(o["observation"]), 5)).astype(np.float32), SEEDS
        )
    )
    assert trained["success_rate"] >= 0.75
    assert trained["success_rate"] - random["success_rate"] >= 0.6
    assert trained["mean_return"] > random["mean_return"] + 4000.0


def test_model_card_states_what_the_shipped_card_says() -> None:
    from pathlib import Path

    text = (Path(__file__).parents[2] / "docs" / "model-card.md").read_text()
    card = pretrained_card()
    assert f"--preset {card['preset']['name']} --seed {card['seed']}" in text
    assert f"--task {card['preset']['task']} --reward {card['preset']['reward']}" in text
    assert f"{card['train_wall_s'] / 60:.1f} min" in text
    assert f"{card['test']['success_rate']:.0%} success" in text
    assert f"{card['test']['violation_rate']:.0%} violations" in text
    best, n = card["best_validation_success"], card["preset"]["eval_episodes"]
    assert f"{round(best * n)} of {n} ({best:.0%})" in text  # e.g. "30 of 30 (100%)"
    assert f"{card['preset']['total_timesteps']:,} transitions" in text
    params = sum(
        p.numel() for n, p in load_pretrained().actor.named_parameters() if "log_std" not in n
    )
    assert f"{params:,} parameters" in text
    gain = load_pretrained().actor.command_gain
    assert gain == card.get("command_gain_added_at_ship", gain)
    if gain < 1.0:  # the filter is part of the agent: the card says so
        assert f"`command_gain = {gain}`" in text and f"--command-gain {gain}" in text
