"""The MPC controller: seeded determinism, exact predictions on the nominal plant, meeting a
target inside its bands, and its place in rollouts, evaluation and the console."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from npprl.control.mpc import MPCController, MPCSettings, from_setpoints, to_setpoints
from npprl.envs import mdp
from npprl.envs.core import TRACE_COLUMNS
from npprl.envs.rollout import PlantBound, run_episodes
from npprl.envs.vector import HeatupVectorEnv
from npprl.evaluation import controllers

STEADY = {"pressure_kgcm2": 27.0, "level_pct": 45.0, "temperature_c": 120.0, "steady": True}
NEAR = {"pressure_kgcm2": 29.0, "level_pct": 50.0, "temperature_c": 126.0}


def test_seeded_mpc_is_deterministic_and_the_seed_matters() -> None:
    def actions(seed: int) -> np.ndarray:
        episodes = run_episodes(
            MPCController(MPCSettings(seed=seed)),
            [3, 4],
            [{"initial_condition": "paper-50"}, {"initial_condition": "paper-90"}],
            max_steps=12,
            record=True,
        )
        return np.stack([e.record for e in episodes if e.record is not None])

    a, b, c = actions(0), actions(0), actions(1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_an_episode_runs_the_same_alone_as_in_a_batch() -> None:
    """Its candidates come from the episode, not from its index in the batch: rerunning one
    episode of a suite (``npprl evaluate --seed``) gives the episode the suite had."""

    def record(seeds: list[int], conditions: list[str]) -> list[np.ndarray]:
        options = [{"initial_condition": c} for c in conditions]
        episodes = run_episodes(MPCController(), seeds, options, max_steps=12, record=True)
        return [e.record for e in episodes if e.record is not None]

    alone = record([4], ["paper-90"])[0]
    batched = record([3, 4], ["paper-50", "paper-90"])[1]
    np.testing.assert_array_equal(alone, batched)


def test_meets_a_simple_target_inside_its_bands() -> None:
    (episode,) = run_episodes(
        MPCController(), [0], [{"initial_condition": STEADY, "target": NEAR}], max_steps=120
    )
    assert episode.violation is None
    assert episode.success, episode.final_info
    final = episode.final_info
    for key, tol in zip(mdp.TARGET_KEYS, mdp.TOLERANCE, strict=True):
        assert abs(final[key] - NEAR[key]) < tol
    assert episode.first_met_s["all"] is not None and episode.first_met_s["all"] < 90 * 60


def test_prediction_is_what_happens_on_the_nominal_plant() -> None:
    env = HeatupVectorEnv(2)
    for i, ic in enumerate(("paper-50", "paper-30")):
        env.batch.reset_env(i, 10 + i, {"initial_condition": ic})
    core = env.core
    mpc = MPCController()
    mpc.bind(core)
    for _ in range(mpc.settings.replan_s // 60):
        env.batch.step(mpc(core.observation()))
    # bit for bit: the float32 action round trip and the inner loops are in the prediction
    np.testing.assert_array_equal(core.plant.temperature_c, mpc.expected_t)
    mpc(core.observation())  # the next replanning: no prediction error, no heat estimate
    np.testing.assert_array_equal(mpc.heat_w, [0.0, 0.0])
    np.testing.assert_array_equal(mpc.pzr_heat_w, [0.0, 0.0])


def test_heat_estimate_follows_a_plant_hotter_than_the_model() -> None:
    (episode,) = run_episodes(
        mpc := MPCController(),
        [0],
        [{"initial_condition": STEADY, "target": NEAR, "plant_params": {"rcp_heat_w": 18e6}}],
        max_steps=60,
    )
    assert episode.violation is None
    assert 1e6 < mpc.heat_w[0] < 5e6  # 3 MW more than the model believes


def test_plans_only_for_running_episodes_and_needs_a_plant() -> None:
    env = HeatupVectorEnv(3)
    for i in range(3):
        env.batch.reset_env(i, i, None)
    mpc = MPCController()
    assert isinstance(mpc, PlantBound)
    with pytest.raises(RuntimeError, match="not bound"):
        mpc(env.core.observation())
    mpc.bind(env.core, np.array([True, False, True]))
    action = mpc(env.core.observation())
    assert action.shape == (3, 5) and action.dtype == np.float32
    assert mpc.has_plan.tolist() == [True, False, True]
    # an episode without a plan holds its setpoints
    np.testing.assert_allclose((action[1] + 1) / 2, env.core.plant.setpoints[1], atol=1e-7)


def test_decision_variables_round_trip_and_split_range() -> None:
    z = np.array([[0.3, 0.6, 0.2], [0.7, -0.4, 0.9]])
    sp = to_setpoints(z, 0.5)
    assert sp[0, 2] > 0 and sp[0, 4] == 0 and sp[1, 2] == 0 and sp[1, 4] > 0
    np.testing.assert_allclose(from_setpoints(sp), z, atol=1e-7)
    # what the environment makes of the float32 action is exactly these setpoints
    action = (2.0 * sp - 1.0).astype(np.float32)
    np.testing.assert_array_equal((action.astype(np.float64) + 1.0) / 2.0, sp)


def test_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="block_s"):
        MPCSettings(block_s=(90,))
    with pytest.raises(ValueError, match="replan_s"):
        MPCSettings(replan_s=30)


def test_evaluation_knows_mpc() -> None:
    spec = controllers.make("mpc", seed=5)
    assert spec.name == "mpc" and isinstance(spec.act, MPCController)
    # the same settings whatever the first episode's seed: an episode of a suite replays
    # alone (npprl evaluate --seed K --episodes 1), its draws keyed by the episode itself
    assert spec.act.settings == controllers.make("mpc", seed=20_000_000).act.settings


@pytest.mark.slow
def test_cli_evaluates_mpc_end_to_end() -> None:
    command = ["evaluate", "--controller", "mpc", "--suite", "cooldown-b", "--episodes", "1"]
    out = subprocess.run(
        [sys.executable, "-m", "npprl.cli", *command],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    assert "controller mpc on cooldown-b: 1 episodes" in out
    assert "success            100.0%" in out


def test_wrapped_in_noisy_sensors_it_is_bound_and_its_loops_see_the_noise() -> None:
    from npprl.evaluation.suites import SENSOR_SIGMA, NoisySensors

    def run(noisy: bool) -> np.ndarray:
        mpc = MPCController()
        controller = NoisySensors(mpc, SENSOR_SIGMA, seed=0) if noisy else mpc
        (episode,) = run_episodes(controller, [7], [None], max_steps=8, record=True)
        assert episode.record is not None
        return episode.record

    clean, noisy = run(False), run(True)
    assert clean.shape == noisy.shape and not np.array_equal(clean, noisy)


def test_pressure_estimate_follows_a_weaker_spray() -> None:
    # a lower pressure target, so that the spray does the work (with the backup heaters
    # staged behind the demand, a rise is made by the heater and leaves the spray shut)
    lower = NEAR | {"pressure_kgcm2": 25.0}
    (episode,) = run_episodes(
        mpc := MPCController(),
        [0],
        [{"initial_condition": STEADY, "target": lower, "plant_params": {"spray_max_kg_s": 4.5}}],
        max_steps=60,
    )
    assert episode.violation is None
    assert mpc.pzr_heat_w[0] > 0  # less spray than the model believes: as if more PZR heat
    assert abs(episode.final_info["pressure_kgcm2"] - lower["pressure_kgcm2"]) < 1.0


@pytest.mark.slow
def test_it_does_not_put_the_cooling_off_until_too_late() -> None:
    """target-steps episode 38 (seed 20,000,038): heating at ~40 °C/h onto a 174.4 °C target,
    plans that kept the RHR Hx closed in their short first blocks and open in their last
    ones overshot to 180 °C and ended 4.8 °C off. With the plan's end held from now among
    the candidates it ends inside the band (docs/control.md, third evaluation)."""
    from npprl.evaluation.suites import episodes

    plan = episodes("target-steps", 39, 20_000_000)
    (episode,) = run_episodes(MPCController(), [plan.seeds[38]], [plan.options[38]], record=True)
    assert episode.success, episode.final_info
    assert episode.record is not None
    late = episode.record[episode.record[:, 0] >= 4 * 3600 + 1800]  # after the last target
    target = late[:, TRACE_COLUMNS.index("target_temperature_c")]
    overshoot = late[:, TRACE_COLUMNS.index("temperature_c")] - target
    assert overshoot.max() < mdp.TOLERANCE[2] + 1.0
