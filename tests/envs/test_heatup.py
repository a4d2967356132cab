"""The single environment: contracts, determinism, reward, options, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from npprl.envs import (
    PAPER_TARGET_RANGES,
    compute_reward,
    denormalize_goal,
    normalize_goal,
    paper_features,
)
from npprl.envs.heatup import HeatupEnv
from npprl.plant import DEVICES, PlantParams
from tests.envs.helpers import make, rollout

INFO_KEYS = {
    "pressure_kgcm2",
    "level_pct",
    "temperature_c",
    "target",
    "devices",
    "objectives_met",
    "violation",
    "time_s",
    "heatup_rate_c_per_h",
    "reward_terms",
    "is_success",
    "plant_valid",
}


def test_registration_and_episode_length() -> None:
    env = make()
    assert env.spec is not None and env.spec.max_episode_steps == 360
    _, info = env.reset(
        seed=0,
        options={
            "initial_condition": {
                "pressure_kgcm2": 30.0,
                "level_pct": 50.0,
                "temperature_c": 120.0,
                "steady": True,
            }
        },
    )
    hold = 2.0 * np.array(list(info["devices"].values())) - 1.0  # a steady plant
    steps = 0
    truncated = False
    while not truncated:
        _, _, terminated, truncated, info = env.step(hold)
        assert not terminated
        steps += 1
    assert info["time_s"] == 21_600.0 and steps == 360


@pytest.mark.parametrize("observe_devices", [False, True])
def test_gymnasium_checker_passes_without_warnings(observe_devices: bool) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(make(observe_devices=observe_devices).unwrapped)


@pytest.mark.parametrize("observe_devices", [False, True])
def test_sb3_checker_passes_without_warnings(observe_devices: bool) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(make(observe_devices=observe_devices).unwrapped, warn=True)


def test_same_seed_same_episode_bit_for_bit() -> None:
    a = rollout(make(), seed=3, steps=360)
    b = rollout(make(), seed=3, steps=360)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for key in ("observation", "achieved_goal", "desired_goal"):
            assert x[0][key].tobytes() == y[0][key].tobytes()
        assert x[1:4] == y[1:4]
        assert x[4] == y[4]
    c = rollout(make(), seed=4, steps=10)
    assert c[0][0]["desired_goal"].tobytes() != a[0][0]["desired_goal"].tobytes()


def test_compute_reward_equals_step_reward_violations_included() -> None:
    env = make()
    steps = rollout(env, seed=0, steps=400, action_seed=1)
    steps += rollout(
        env, seed=1, steps=200, action_seed=2, options={"initial_condition": "paper-90"}
    )
    ag = np.array([s[0]["achieved_goal"] for s in steps if s[4]["time_s"] > 0])
    dg = np.array([s[0]["desired_goal"] for s in steps if s[4]["time_s"] > 0])
    rewards = np.array([s[1] for s in steps if s[4]["time_s"] > 0])
    terminated = np.array([s[2] for s in steps if s[4]["time_s"] > 0])
    assert terminated.sum() >= 2  # violations are part of the sample
    np.testing.assert_array_equal(env.unwrapped.compute_reward(ag, dg, None), rewards)
    np.testing.assert_array_equal(compute_reward(ag, dg, [{}] * len(ag)), rewards)
    for s in steps:
        if s[4]["time_s"] > 0:
            assert s[1] == pytest.approx(sum(s[4]["reward_terms"].values()), abs=1e-12)
            assert s[2] == (s[4]["violation"] is not None)


def test_reward_is_the_papers() -> None:
    state = normalize_goal([26.0, 50.0, 120.0])
    assert compute_reward(state, state) == pytest.approx(30.1)
    near = normalize_goal([26.9, 51.9, 122.9])
    assert compute_reward(state, near) == pytest.approx(30.1)
    far = normalize_goal([27.1, 52.1, 123.1])
    assert compute_reward(state, far) == pytest.approx(0.1)
    assert compute_reward(state, normalize_goal([26.0, 60.0, 130.0])) == pytest.approx(10.1)
    low_level = normalize_goal([26.0, 16.0, 120.0])
    assert compute_reward(low_level, low_level) == pytest.approx(20.1)  # 0.1 + 30 - 10
    batch = np.stack([state, low_level])
    np.testing.assert_allclose(compute_reward(batch, batch), [30.1, 20.1])


def test_observations_stay_inside_their_spaces() -> None:
    for observe_devices in (False, True):
        env = make(observe_devices=observe_devices)
        for obs, *_ in rollout(env, seed=5, steps=500, action_seed=5):
            assert env.observation_space.contains(obs)
            assert np.isfinite(obs["observation"]).all()


def test_info_has_every_documented_key() -> None:
    env = make()
    _, info = env.reset(seed=0)
    assert set(info) == INFO_KEYS
    _, _, _, _, info = env.step(np.zeros(5))
    assert set(info) == INFO_KEYS
    assert set(info["devices"]) == set(DEVICES)
    assert set(info["objectives_met"]) == {"pressure", "level", "temperature"}
    assert set(info["reward_terms"]) == {
        "survival",
        "pressure",
        "level",
        "temperature",
        "constraint",
    }
    assert info["time_s"] == 60.0


def test_paper_features_are_recoverable() -> None:
    env = make()
    obs, info = env.reset(seed=0)
    obs, *_, info = env.step(np.zeros(5))
    f = paper_features(obs)
    np.testing.assert_allclose(
        f["current"], [info["pressure_kgcm2"], info["level_pct"], info["temperature_c"]], rtol=1e-6
    )
    np.testing.assert_allclose(f["target"], list(info["target"].values()), rtol=1e-6)
    np.testing.assert_allclose(f["deviation"], f["target"] - f["current"])
    assert f["change"].shape == (3,)


def test_action_maps_to_setpoints() -> None:
    env = make()
    env.reset(
        seed=0,
        options={
            "initial_condition": {
                "pressure_kgcm2": 26.0,
                "level_pct": 50.0,
                "temperature_c": 80.0,
                "devices": [0.5, 0.5, 0.5, 0.5, 0.0],
            }
        },
    )
    _, _, _, _, info = env.step(np.array([1.0, -1.0, 0.2, -0.6, 1.0]))
    d = info["devices"]
    assert d["heater"] == pytest.approx(0.6) and d["rhr_hx_discharge"] == pytest.approx(0.2)
    assert d["spray"] == 1.0
    assert d["charging"] > 0.95 and d["letdown"] < 0.05  # toggles: 3.76 %/s


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_action_is_refused_and_loses_nothing(bad: float) -> None:
    env = make()
    env.reset(seed=0)
    before = env.unwrapped.plant.get_state().rows.copy()
    action = np.zeros(5)
    action[3] = bad
    with pytest.raises(ValueError, match="rhr_hx_discharge"):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.plant.get_state().rows, before)
    obs, _, _, _, info = env.step(np.zeros(5))  # still usable: the refused step never ran
    assert info["time_s"] == 60.0 and env.observation_space.contains(obs)


@pytest.mark.parametrize("shape", [(4,), (1, 5), (5, 1), ()])
def test_wrong_action_shape_is_refused(shape: tuple[int, ...]) -> None:
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected \(5,\)"):
        env.step(np.zeros(shape))


def test_text_action_is_refused() -> None:
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.array(["a"] * 5))


def test_out_of_range_actions_are_clipped() -> None:
    env = make()
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0, 0.0, 3.0, -7.0, 0.0]))
    assert info["devices"]["heater"] == 1.0 and info["devices"]["rhr_hx_discharge"] == 0.0
    assert env.unwrapped.core.action_clip_count[0] == 1


def test_violation_terminates_with_its_name() -> None:
    env = make()
    env.reset(seed=0, options={"initial_condition": "paper-30"})
    for _ in range(30):
        _, _, terminated, _, info = env.step(np.array([-1.0, 1.0, 0.0, 0.0, -1.0]))
        if terminated:
            break
    assert terminated and info["violation"] == "level_low"
    assert info["reward_terms"]["constraint"] == -10.0
    assert not info["is_success"]


def test_set_target_mid_episode() -> None:
    env = make()
    env.reset(seed=0)
    env.unwrapped.set_target(pressure_kgcm2=30.0)
    obs, *_, info = env.step(np.zeros(5))
    assert info["target"]["pressure_kgcm2"] == 30.0
    assert denormalize_goal(obs["desired_goal"])[0] == pytest.approx(30.0, rel=1e-6)
    corner = {"pressure_kgcm2": 44.0, "level_pct": 50.0, "temperature_c": 176.0}
    env.unwrapped.set_target(**corner)  # all three at once, hot and at high pressure
    obs, *_, info = env.step(np.zeros(5))
    assert info["target"] == corner
    np.testing.assert_allclose(
        denormalize_goal(obs["desired_goal"]), [44.0, 50.0, 176.0], rtol=1e-6
    )


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ({"level_pct": 99.5}, r"level_pct = 99.5: allowed range is \[19.0, 97.0\]"),
        ({"level_pct": 10.0}, "level_pct = 10.0"),
        ({"pressure_kgcm2": 17.5}, r"pressure_kgcm2 = 17.5 at .* allowed range"),
        ({"temperature_c": 400.0}, r"temperature_c = 400.0: allowed range"),
        ({"pressure_kgcm2": float("nan")}, "not finite"),
        ({"pressure_kgcm2": "high"}, "is not a number"),
        ({"pressure": 30.0}, "unknown key"),
    ],
)
def test_set_target_outside_the_allowed_ranges_is_refused(target: dict, message: str) -> None:
    env = make()
    env.reset(seed=0)
    before = env.unwrapped.core.targets.copy()
    with pytest.raises(ValueError, match=message):
        env.unwrapped.set_target(**target)
    np.testing.assert_array_equal(env.unwrapped.core.targets, before)


def test_table1_final_pressure_is_an_allowed_target() -> None:
    """Table 1 ends at 45 kg/cm², above the random targets' range: accepted and pursued."""
    env = make()
    table1 = {"pressure_kgcm2": 45.0, "level_pct": 50.0, "temperature_c": 176.0}
    assert table1["pressure_kgcm2"] > PAPER_TARGET_RANGES[0][1]
    obs, info = env.reset(seed=0, options={"target": table1})
    assert info["target"] == table1
    np.testing.assert_allclose(
        denormalize_goal(obs["desired_goal"]), [45.0, 50.0, 176.0], rtol=1e-6
    )
    _, _, _, _, info = env.step(np.zeros(5))
    assert info["target"] == table1  # held, not redrawn


def test_reset_options() -> None:
    env = make()
    _, info = env.reset(
        seed=0,
        options={
            "initial_condition": {"pressure_kgcm2": 30.0, "level_pct": 40.0, "temperature_c": 120.0}
        },
    )
    assert info["pressure_kgcm2"] == pytest.approx(30.0)
    assert info["level_pct"] == pytest.approx(40.0)
    _, info = env.reset(options={"plant_params": {"decay_heat_w": 4e6}})
    assert env.unwrapped.plant.params[0].decay_heat_w == 4e6
    env.reset()
    assert env.unwrapped.plant.params[0] == PlantParams()  # overrides last one episode
    for name, level in (("paper-90", 90.0), ("paper-50", 50.0), ("paper-30", 30.0)):
        _, info = env.reset(options={"initial_condition": name})
        assert info["level_pct"] == pytest.approx(level)
        assert 24.6 <= info["pressure_kgcm2"] <= 28.1


def test_steady_initial_condition_holds() -> None:
    env = make()
    _, info = env.reset(
        seed=0,
        options={
            "initial_condition": {
                "pressure_kgcm2": 33.0,
                "level_pct": 80.0,
                "temperature_c": 160.0,
                "steady": True,
            }
        },
    )
    hold = 2.0 * np.array(list(info["devices"].values())) - 1.0
    for _ in range(30):
        _, _, _, _, info = env.step(hold)
    assert info["pressure_kgcm2"] == pytest.approx(33.0, abs=0.1)
    assert info["level_pct"] == pytest.approx(80.0, abs=0.2)
    assert info["temperature_c"] == pytest.approx(160.0, abs=0.1)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"initial": "paper-90"}, "unknown reset option"),
        ({"initial_condition": "paper-70"}, "paper-70"),
        ({"initial_condition": {"pressure_kgcm2": 26.0}}, "missing"),
        (
            {
                "initial_condition": {
                    "pressure_kgcm2": 26.0,
                    "level_pct": 150.0,
                    "temperature_c": 80.0,
                }
            },
            "level_pct = 150.0",
        ),
        (
            {
                "initial_condition": {
                    "pressure_kgcm2": 26.0,
                    "level_pct": 50.0,
                    "temperature_c": 80.0,
                    "steady": True,
                }
            },
            "cannot be held",
        ),
        ({"target": {"pressure_kgcm2": 26.0}}, "missing"),
        ({"plant_params": {"decay_heat": 1.0}}, "decay_heat"),
        ({"plant_params": {"pzr_volume_m3": -1.0}}, "pzr_volume_m3 = -1.0"),
        ({"target_schedule": [(60.0, {"level_pct": 50.0})]}, "missing"),
    ],
)
def test_bad_reset_options_are_refused(options: dict, message: str) -> None:
    env = make()
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


def test_bad_constructor_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="observe_devices"):
        HeatupEnv(observe_devices="yes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="target range"):
        HeatupEnv(target_ranges={"level_pct": (60.0, 20.0)})
    with pytest.raises(TypeError, match="render_mode = 'human': this environment renders"):
        HeatupEnv(render_mode="human")  # type: ignore[arg-type]
    assert HeatupEnv(render_mode=None).render_mode is None


def test_other_target_ranges_are_an_option() -> None:
    env = make(target_ranges={"pressure_kgcm2": (40.0, 44.0), "temperature_c": (170.0, 176.0)})
    for seed in range(5):
        _, info = env.reset(seed=seed)
        assert 40.0 <= info["target"]["pressure_kgcm2"] <= 44.0
