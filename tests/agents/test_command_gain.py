"""The agent's own command filter (preset ``command_gain``): trained in the loop, carried by
the actor, its ONNX file and everything that runs them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from npprl.agents import FAST, ActorPolicy
from npprl.agents.onnx_export import export
from npprl.agents.training import actor_card, build_model, evaluate_model
from npprl.agents.vec_env import SB3HeatupVecEnv
from npprl.deploy import OnnxPolicy
from npprl.envs.core import DEVICE_FEATURES
from npprl.envs.mdp import filtered
from npprl.envs.rollout import run_episodes, summarize
from npprl.explain import attribute
from tests.tolerances import ACTION_ATOL

GAIN = 0.5
PRESET = FAST.replace(n_envs=3, learning_starts=1200, buffer_size=3000, command_gain=GAIN)


def _model(preset=PRESET) -> object:  # type: ignore[no-untyped-def]
    env = SB3HeatupVecEnv(
        num_envs=preset.n_envs,
        observe_devices=preset.observe_devices,
        observe_rate_limit=preset.observe_rate_limit,
        command_gain=preset.command_gain,
    )
    return build_model(preset, env, 0, None)


def _actor(model: object, preset=PRESET) -> ActorPolicy:  # type: ignore[no-untyped-def]
    return ActorPolicy.from_sb3(model, {**actor_card(preset), "seed": 0})


def _columns(actor: ActorPolicy) -> slice:
    c = actor.actor.device_column
    assert c is not None
    return slice(c, c + len(DEVICE_FEATURES))


def test_the_actor_moves_each_device_gain_of_the_way_from_where_it_is() -> None:
    model = _model()
    actor = _actor(model)
    assert actor.card.command_gain == GAIN and actor.actor.command_gain == GAIN
    env = SB3HeatupVecEnv(num_envs=4, observe_devices=True, observe_rate_limit=True)
    obs = env.reset()
    rng = np.random.default_rng(1)
    for _ in range(15):
        raw, _ = model.predict(obs, deterministic=True)  # type: ignore[attr-defined]
        ours, _ = actor.predict(obs)
        here = 2.0 * obs["observation"][:, _columns(actor)] - 1.0
        expected = filtered(raw, obs["observation"][:, _columns(actor)], GAIN)
        np.testing.assert_allclose(ours, expected, rtol=0, atol=ACTION_ATOL)
        # both sides carry one implementation's rounding
        np.testing.assert_allclose(ours - here, GAIN * (raw - here), rtol=0, atol=2 * ACTION_ATOL)
        obs, *_ = env.step(rng.uniform(-1, 1, (4, 5)).astype(np.float32))
    noisy, _ = actor.predict(obs, deterministic=False)
    here = 2.0 * obs["observation"][:, _columns(actor)] - 1.0
    assert np.all(np.abs(noisy - here) <= GAIN * (1.0 + np.abs(here)) + 1e-6)
    # without the key (every card before npprl 0.6): no filter
    plain = ActorPolicy.from_sb3(model, {"observe_devices": True, "observe_rate_limit": True})
    raw, _ = model.predict(obs, deterministic=True)  # type: ignore[attr-defined]
    np.testing.assert_allclose(plain.predict(obs)[0], raw, rtol=0, atol=ACTION_ATOL)


def test_the_training_env_filters_what_sac_samples_as_the_actor_does() -> None:
    ours = SB3HeatupVecEnv(num_envs=2, observe_devices=True, command_gain=GAIN)
    plain = SB3HeatupVecEnv(num_envs=2, observe_devices=True)
    ours.seed(7)
    plain.seed(7)
    obs, plain_obs = ours.reset(), plain.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        raw = rng.uniform(-1, 1, (2, 5)).astype(np.float32)
        np.testing.assert_array_equal(obs["observation"], plain_obs["observation"])
        obs, _, done, _ = ours.step(raw)
        plain_obs, *_ = plain.step(filtered(raw, plain_obs["observation"][:, 8:13], GAIN))
        assert not done.any()
        np.testing.assert_array_equal(ours.core.values(), plain.core.values())
        np.testing.assert_array_equal(ours.core.plant.devices, plain.core.plant.devices)
    moved = np.abs(np.diff([ours.core.plant.setpoints, plain.core.plant.setpoints], axis=0))
    assert moved.max() == 0.0 and ours.command_gain == GAIN
    with pytest.raises(ValueError, match=r"command gain = 0\.5 needs observe_devices = true"):
        SB3HeatupVecEnv(num_envs=1, command_gain=GAIN)
    with pytest.raises(ValueError, match=r"command gain = 0\.0"):
        SB3HeatupVecEnv(num_envs=1, observe_devices=True, command_gain=0.0)


def test_validation_during_training_scores_the_actor_that_is_saved() -> None:
    model = _model()
    actor = _actor(model)
    seeds = [5, 6]
    validated = evaluate_model(model, seeds, PRESET)  # type: ignore[arg-type]
    saved = summarize(
        run_episodes(
            lambda o: actor.predict(o)[0],
            seeds,
            observe_devices=True,
            observe_rate_limit=True,
            task=PRESET.task,
        )
    )
    assert validated == saved


def test_onnx_file_and_attributions_carry_the_filter(tmp_path: Path) -> None:
    actor = _actor(_model())
    actor.save(tmp_path / "actor")
    loaded = ActorPolicy.load(tmp_path / "actor")
    assert json.loads((tmp_path / "actor" / "actor.json").read_text())["command_gain"] == GAIN
    runtime = OnnxPolicy(export(loaded, tmp_path / "actor.onnx"))
    assert runtime.card.command_gain == GAIN
    env = SB3HeatupVecEnv(num_envs=5, observe_devices=True, observe_rate_limit=True)
    obs = env.reset()
    rng = np.random.default_rng(2)
    for _ in range(10):
        torch_action = loaded.predict(obs)[0]
        np.testing.assert_allclose(runtime.predict(obs)[0], torch_action, rtol=0, atol=ACTION_ATOL)
        obs, *_ = env.step(rng.uniform(-1, 1, (5, 5)).astype(np.float32))
    why = attribute(loaded, obs, steps=64)
    np.testing.assert_allclose(why.actions, loaded.predict(obs)[0], rtol=0, atol=ACTION_ATOL)
    # the filtered action is linear in the device positions: they now carry a share of it
    devices = [why.inputs.index(n) for n in DEVICE_FEATURES]
    assert np.abs(why.values[:, :, devices]).sum() > 0.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"command_gain": 0.0}, r"preset fast: command_gain = 0.0: allowed range is \[0.01, 1.0\]"),
        ({"command_gain": 1.5}, r"preset fast: command_gain = 1.5: allowed range is \[0.01, 1.0\]"),
        (
            {"command_gain": 0.5, "observe_devices": False},
            "command_gain = 0.5 needs observe_devices = true",
        ),
    ],
)
def test_a_preset_with_a_bad_gain_is_refused_by_name(change: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError, match=message):
        FAST.replace(**change)


@pytest.mark.parametrize(
    ("card", "message"),
    [
        ({"observe_devices": True, "command_gain": 2.0}, r"command_gain = 2\.0: allowed range"),
        (
            {"observe_devices": True, "command_gain": "half"},
            "command_gain = 'half' is not a number",
        ),
        ({"observe_devices": False, "command_gain": 0.5}, "needs observe_devices = true"),
    ],
)
def test_an_actor_card_with_a_bad_gain_is_refused_by_name(
    tmp_path: Path,
    card: dict,
    message: str,  # type: ignore[type-arg]
) -> None:
    actor = ActorPolicy.from_sb3(
        _model(FAST.replace(n_envs=2, learning_starts=800, buffer_size=2000)),
        {
            "observe_devices": True,
            "observe_rate_limit": True,
        },
    )
    actor.save(tmp_path)
    written = json.loads((tmp_path / "actor.json").read_text())
    (tmp_path / "actor.json").write_text(json.dumps({**written, **card}))
    with pytest.raises(ValueError, match=message):
        ActorPolicy.load(tmp_path)
