"""The lookahead engine: read-only on the live plant, equal to a direct simulation, limits
scored with the right time."""

from __future__ import annotations

import numpy as np
import pytest

from npprl.control.lookahead import (
    HEATUP_RATE,
    LEVEL_HIGH,
    LIMITS,
    MODEL_VALIDITY,
    PT_HIGH,
    Limits,
    Lookahead,
    predict,
    score,
    with_models,
)
from npprl.plant import Plant, PlantParams, PlantState, Violation

HOLD = [0.5, 0.5, 0.5, 0.5, 0.0]
BLOCKS = (300, 600, 900)


def live(substeps: int = 1) -> Plant:
    """Three live plants, an hour and a bit into different episodes (history filled)."""
    plant = Plant(3, seed=1, substeps=substeps)
    plant.reset_snapshot(["paper-90", "paper-50", "paper-30"])
    plant.step(
        [[0.45, 0.5, 0.7, 0.5, 0.3], [0.5, 0.5, 0.6, 0.6, 0.3], [0.6, 0.5, 0.7, 0.3, 0.3]], 3900
    )
    assert plant.valid.all() and (plant.violation == 0).all()
    return plant


def twin(plant: Plant, i: int, params: PlantParams | None = None) -> Plant:
    """A one-plant copy of live plant i, to simulate directly."""
    s = plant.get_state()
    one = Plant(1, params=params or plant.params[i], substeps=plant.substeps)
    one.set_state(
        PlantState(
            s.rows[[i]],
            s.setpoints[[i]],
            s.history[[i]],
            s.history_count[[i]],
            s.clip_count[[i]],
        )
    )
    return one


def candidates(m: int, k: int, b: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, 1.0, (m, k, b, 5))


def direct(one: Plant, plan: np.ndarray, blocks: tuple[int, ...], sample_s: int = 60) -> dict:
    """Step ``one`` through the plan, reading what a prediction reads at each sample."""
    out: dict[str, list] = {k: [] for k in ("p", "v", "t", "rate", "dev", "code")}
    for b, d in enumerate(blocks):
        for _ in range(d // sample_s):
            one.step(plan[b], seconds=sample_s)
            out["p"].append(one.pressure_kgcm2[0])
            out["v"].append(one.level_pct[0])
            out["t"].append(one.temperature_c[0])
            out["rate"].append(one.temperature_rise_last_hour_c[0])
            out["dev"].append(one.devices[0])
            out["code"].append(int(one.violation[0]))
    return {k: np.array(v) for k, v in out.items()}


def test_live_plant_is_untouched() -> None:
    plant = live()
    before = plant.get_state()
    params = plant.params
    sp = candidates(3, 6, 3)
    sp[:, 0] = [1.0, 0.0, 1.0, 0.0, 0.0]  # fills the PZR: a clone leaves the model's validity
    pred = Lookahead().predict(plant, sp, BLOCKS, params=PlantParams(decay_heat_w=4e6))
    assert not pred.valid.all()
    after = plant.get_state()
    for name in ("rows", "setpoints", "history", "history_count", "clip_count"):
        np.testing.assert_array_equal(getattr(after, name), getattr(before, name), err_msg=name)
    assert plant.params == params


@pytest.mark.parametrize("substeps", [1, 3])
def test_prediction_equals_direct_simulation(substeps: int) -> None:
    plant = live(substeps)
    sp = candidates(3, 5, 3)
    pred = Lookahead().predict(plant, sp, BLOCKS)
    assert pred.pressure_kgcm2.shape == (3, 5, 30)
    np.testing.assert_array_equal(pred.time_s, 60.0 * np.arange(1, 31))
    for i in range(3):
        for c in (0, 4):
            ref = direct(twin(plant, i), sp[i, c], BLOCKS)
            np.testing.assert_array_equal(pred.pressure_kgcm2[i, c], ref["p"])
            np.testing.assert_array_equal(pred.level_pct[i, c], ref["v"])
            np.testing.assert_array_equal(pred.temperature_c[i, c], ref["t"])
            np.testing.assert_array_equal(pred.rise_last_hour_c[i, c], ref["rate"])
            np.testing.assert_array_equal(pred.devices[i, c], ref["dev"])


def test_one_live_plant_per_second_samples_and_subset_of_indices() -> None:
    plant = live()
    sp = candidates(1, 4, 2)[0]
    pred = predict(plant, sp, (30, 20), indices=[2], sample_s=1)
    assert pred.level_pct.shape == (1, 4, 50)
    ref = direct(twin(plant, 2), sp[3], (30, 20), sample_s=1)
    np.testing.assert_array_equal(pred.pressure_kgcm2[0, 3], ref["p"])


def test_deterministic_and_independent_of_the_rest_of_the_batch() -> None:
    plant = live()
    sp = candidates(3, 8, 3)
    engine = Lookahead()
    a = engine.predict(plant, sp, BLOCKS)
    b = engine.predict(plant, sp, BLOCKS)  # the clone batch is reused
    c = predict(plant, sp[[1], 2:3], BLOCKS, indices=[1])  # alone, fresh engine
    np.testing.assert_array_equal(a.margin, b.margin)
    np.testing.assert_array_equal(a.pressure_kgcm2, b.pressure_kgcm2)
    np.testing.assert_array_equal(a.temperature_c[1, 2], c.temperature_c[0, 0])


def test_perturbed_models_per_candidate_and_ensembles() -> None:
    plant = live()
    models = [PlantParams(), PlantParams(rcp_heat_w=12e6), PlantParams(decay_heat_w=4e6)]
    plan = candidates(3, 2, 3)
    sp, per = with_models(plan, models)
    assert sp.shape == (3, 6, 3, 5) and len(per) == 6
    pred = Lookahead().predict(plant, sp, BLOCKS, params=per)
    for c in range(2):
        for e, model in enumerate(models):
            ref = direct(twin(plant, 1, model), plan[1, c], BLOCKS)
            np.testing.assert_array_equal(pred.temperature_c[1, c * 3 + e], ref["t"])
    # less heat in: cooler; more: warmer (live plant 1 stays valid under every candidate)
    assert pred.valid[1].all()
    t_end = pred.temperature_c[1, :, -1].reshape(2, 3)
    assert (t_end[:, 1] < t_end[:, 0]).all() and (t_end[:, 2] > t_end[:, 0]).all()


def _time_of_first(codes: np.ndarray, code: int) -> float:
    hit = np.flatnonzero(codes == code)
    return float(60 * (hit[0] + 1)) if hit.size else np.inf


def test_a_violating_candidate_is_scored_with_the_right_time() -> None:
    plant = Plant(1)
    plant.reset(level_pct=85.0, pressure_kgcm2=26.0, temperature_c=80.0)
    fill = [1.0, 0.0, 0.0, 0.5, 1.0]  # charging open, letdown shut, spray on: level to 99%
    press = [0.5, 0.5, 1.0, 0.5, 0.0]  # all heaters, no spray at 80 °C: above the PT curve
    safe = [0.5, 0.5, 0.5, 0.5, 0.3]  # heater demand 0.5 against spray 0.3: held
    sp = np.array([[fill] * 3, [press] * 3, [safe] * 3])
    pred = predict(plant, sp, BLOCKS)
    ref_fill = direct(twin(plant, 0), sp[0], BLOCKS)["code"]
    ref_press = direct(twin(plant, 0), sp[1], BLOCKS)["code"]
    t_fill = _time_of_first(ref_fill, Violation.LEVEL_HIGH)
    t_press = _time_of_first(ref_press, Violation.PT_HIGH)
    assert np.isfinite(t_fill) and np.isfinite(t_press)
    assert pred.violation.tolist() == [[LEVEL_HIGH, PT_HIGH, -1]]
    assert pred.violation_labels() == [["level_high", "pt_high", None]]
    assert pred.time_to_violation_s.tolist() == [[t_fill, t_press, np.inf]]
    assert pred.time_to_s[0, 0, LEVEL_HIGH] == t_fill
    assert pred.time_to_s[0, 0, MODEL_VALIDITY] >= t_fill  # the PZR then fills solid
    assert pred.violates.tolist() == [[True, True, False]]
    # the margin before the violation is positive and shrinks to it
    assert pred.margin[0, 0, int(t_fill // 60) - 2, LEVEL_HIGH] > 0
    assert pred.min_margin[0, 0, LEVEL_HIGH] < 0
    # the score ranks the safe candidate first, and the earlier violation worse
    s = score(pred, [[26.0, 60.0, 80.0]], plant.setpoints)
    assert s.total[0, 2] < min(s.total[0, 0], s.total[0, 1])
    assert (s.terms["violation"][0, :2] > 0).all() and s.terms["violation"][0, 2] == 0
    early = int(np.argmin(pred.time_to_violation_s[0, :2]))
    assert s.terms["violation"][0, early] == s.terms["violation"][0, :2].max()


def test_margins_tighten_limits() -> None:
    plant = Plant(1)
    plant.reset(level_pct=85.0, pressure_kgcm2=26.0, temperature_c=80.0)
    sp = np.array([[[1.0, 0.0, 0.0, 0.5, 1.0]] * 3])
    plain = predict(plant, sp, BLOCKS)
    tight = predict(plant, sp, BLOCKS, limits=Limits(level_margin_pct=5.0))
    assert tight.time_to_s[0, 0, LEVEL_HIGH] < plain.time_to_s[0, 0, LEVEL_HIGH]
    first = int(tight.time_to_s[0, 0, LEVEL_HIGH] // 60) - 1
    assert tight.level_pct[0, 0, first] > 94.0 >= tight.level_pct[0, 0, first - 1]


def test_heatup_rate_limit_over_the_rolling_hour() -> None:
    plant = Plant(1)
    plant.reset(level_pct=50.0, pressure_kgcm2=26.0, temperature_c=80.0)
    sp = np.array([[[0.5, 0.5, 0.5, 0.0, 0.3]] * 3, [[0.5, 0.5, 0.5, 1.0, 0.3]] * 3])
    pred = predict(plant, sp, (1200, 1200, 1200), limits=Limits(heatup_rate_limit_c_per_h=30.0))
    rate = direct(twin(plant, 0), sp[0], (1200, 1200, 1200))["rate"]
    np.testing.assert_array_equal(pred.rise_last_hour_c[0, 0], rate)
    assert rate.max() > 30.0
    expected = 60.0 * (np.flatnonzero(rate > 30.0)[0] + 1)
    assert pred.time_to_s[0, 0, HEATUP_RATE] == expected
    assert pred.violation_labels()[0][0] == "heatup_rate"
    assert not pred.violates[0, 1]  # RHR Hx open: cooling, no limit crossed
    no_limit = predict(plant, sp, (1200, 1200, 1200))
    assert np.isinf(no_limit.time_to_s[..., HEATUP_RATE]).all()


def test_an_early_fast_heatup_the_environment_allows_is_not_a_violation() -> None:
    """Ten minutes into a heat-up at over 30 °C/h, the rise of the hour is a few °C: the
    environment allows it (the rate extrapolated from ten minutes would not)."""
    plant = Plant(1)
    plant.reset(level_pct=50.0, pressure_kgcm2=26.0, temperature_c=80.0)
    sp = np.array([[[0.5, 0.5, 0.5, 0.0, 0.3]]])
    pred = predict(plant, sp, (600,), limits=Limits(heatup_rate_limit_c_per_h=30.0))
    one = twin(plant, 0)
    one.step(sp[0, 0], seconds=600)
    assert one.heatup_rate_c_per_h[0] > 30.0 > one.temperature_rise_last_hour_c[0]
    assert not pred.violates[0, 0]
    assert LIMITS[HEATUP_RATE] == "heatup_rate"


@pytest.mark.parametrize(
    ("setpoints", "blocks", "match"),
    [
        (np.full((2, 3, 2, 5), 0.5), BLOCKS, "expected"),
        (np.full((1, 3, 2, 5), 0.5), BLOCKS, "2 blocks but block_s has 3"),
        (np.full((1, 3, 2, 5), 0.5), (90, 60), "not a multiple"),
        (np.full((1, 3, 1, 5), np.nan), (60,), "finite"),
    ],
)
def test_bad_input_is_refused(setpoints: np.ndarray, blocks: tuple[int, ...], match: str) -> None:
    plant = live()
    with pytest.raises(ValueError, match=match):
        predict(plant, setpoints, blocks, indices=[0])


def test_hold_costs_no_travel() -> None:
    plant = live()
    now = plant.setpoints
    sp = np.repeat(now[:, None, None, :], 3, axis=2)
    pred = predict(plant, sp, BLOCKS)
    s = score(pred, [[27.0, 50.0, 150.0]] * 3, now)
    assert (s.terms["travel"] == 0).all()


def test_recovery_policy_takes_over_after_the_blocks() -> None:
    plant = live()
    sp = candidates(3, 2, 1)
    calls: list[int] = []

    def recover(clones: Plant, j: int) -> np.ndarray:
        calls.append(j)
        out = clones.devices
        out[:, 4] = np.where(clones.pressure_kgcm2 > 27.0, 1.0, 0.0)  # spray on when high
        return out

    pred = predict(plant, sp, (300,), recovery=recover, recovery_s=600)
    assert calls == list(range(10)) and pred.time_s[-1] == 900.0
    np.testing.assert_array_equal(pred.setpoints[:, :, :5], np.repeat(sp, 5, axis=2))
    # the same as a direct simulation that applies the same rule
    one = twin(plant, 1)
    one.step(sp[1, 1, 0], seconds=300)
    for _ in range(10):
        rule = one.devices
        rule[:, 4] = np.where(one.pressure_kgcm2 > 27.0, 1.0, 0.0)
        one.step(rule, seconds=60)
    assert one.pressure_kgcm2[0] == pred.pressure_kgcm2[1, 1, -1]
    with pytest.raises(ValueError, match="recovery"):
        predict(plant, sp, (300,), recovery_s=600)
    with pytest.raises(ValueError, match="shape"):
        predict(plant, sp, (300,), recovery=lambda c, j: np.zeros(5), recovery_s=60)


def test_feedback_law_within_the_blocks_and_per_clone_models() -> None:
    plant = live()
    sp = candidates(2, 3, 2)
    seen: list[int] = []

    def law(clones: Plant, s: int, planned: np.ndarray) -> np.ndarray:
        seen.append(s)
        out = planned.copy()
        out[:, 4] = np.clip(clones.pressure_kgcm2 - 26.0, 0.0, 1.0)  # spray follows P
        return out

    models = [PlantParams(rcp_heat_w=w) for w in (12e6, 14e6, 16e6, 13e6, 15e6, 17e6)]
    pred = predict(plant, sp, (120, 180), indices=[0, 2], params=models, feedback=law)
    assert seen == list(range(5))
    one = twin(plant, 2, models[5])
    for b, d in enumerate((120, 180)):
        for _ in range(d // 60):
            planned = sp[1, 2, b][None].copy()
            planned[:, 4] = np.clip(one.pressure_kgcm2 - 26.0, 0.0, 1.0)
            one.step(planned, seconds=60)
    assert one.pressure_kgcm2[0] == pred.pressure_kgcm2[1, 2, -1]
    np.testing.assert_array_equal(pred.setpoints[1, 2, -1], one.setpoints[0])
    with pytest.raises(ValueError, match="per clone"):
        predict(plant, sp, (120, 180), indices=[0, 2], params=models[:4])
