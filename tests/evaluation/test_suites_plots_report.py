from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from npprl.baselines.pi import PIController
from npprl.envs import mdp
from npprl.envs.core import TRACE_COLUMNS
from npprl.envs.rollout import Controller, run_episodes
from npprl.evaluation import plots, suites
from npprl.evaluation.report import write_report
from npprl.plant import PlantParams


def _not_blank(path: Path) -> None:
    image = mpimg.imread(path)
    assert image.shape[0] > 200 and image.shape[1] > 200
    assert image[..., :3].std() > 0.05  # real content, not an empty canvas


ROBUSTNESS_RANGES = {
    "rcp_heat_w": (0.8, 1.2),
    "decay_heat_w": (0.5, 2.0),
    "rhr_ua_w_per_k": (0.8, 1.2),
    "spray_max_kg_s": (0.8, 1.2),
}
"""The suite's stated perturbations (``npprl.evaluation.suites``): factor on the default."""


def test_robustness_suite_perturbs_within_the_stated_ranges() -> None:
    plan = suites.episodes("robustness", 200, seed=0)
    base = PlantParams()
    assert all(set(o["plant_params"]) == set(ROBUSTNESS_RANGES) for o in plan.options)
    for name, (lo, hi) in ROBUSTNESS_RANGES.items():
        factor = np.array([o["plant_params"][name] for o in plan.options]) / getattr(base, name)
        assert lo <= factor.min() and factor.max() <= hi, name
        margin = 0.1 * (hi - lo)  # and 200 draws reach near both ends
        assert factor.min() < lo + margin and factor.max() > hi - margin, name
    again = suites.episodes("robustness", 200, seed=0)
    assert again.options == plan.options
    with pytest.raises(ValueError, match="unknown suite"):
        suites.episodes("nowhere", 1, 0)


def test_only_the_robustness_suite_carries_sensor_noise() -> None:
    """The stated 1 sigma (P 0.2 kg/cm², V 0.5%, T 0.5 °C). That ``evaluate`` applies it,
    and at that sigma, is test_noise_applied's."""
    for suite in suites.SUITES:
        sigma = suites.episodes(suite, 1, seed=0).sensor_sigma
        if suite == suites.ROBUSTNESS:
            np.testing.assert_array_equal(sigma, [0.2, 0.5, 0.5])
        else:
            assert sigma is None, suite


def test_noisy_sensors_fool_the_controller_not_the_plant() -> None:
    """A scripted controller's actions reach the plant unchanged through NoisySensors, and
    the plant answers them exactly as without: only what the controller sees is noisy."""
    script = np.random.default_rng(1).uniform(-1, 1, (8, 5)).astype(np.float32)

    def scripted(seen: list[np.ndarray]) -> Controller:
        def act(obs: dict[str, np.ndarray]) -> np.ndarray:
            seen.append(mdp.denormalize_goal(obs["achieved_goal"][0]))
            return script[len(seen) - 1][None, :]

        return act

    truth: list[np.ndarray] = []
    measured: list[np.ndarray] = []
    (clean,) = run_episodes(scripted(truth), [3], max_steps=8, record=True)
    noisy_controller = suites.NoisySensors(scripted(measured), suites.SENSOR_SIGMA, seed=0)
    (noisy,) = run_episodes(noisy_controller, [3], max_steps=8, record=True)
    assert clean.record is not None and noisy.record is not None
    assert clean.record.tobytes() == noisy.record.tobytes()  # the plant saw the same actions
    # ... and did what they said: heater, RHR Hx and spray at (a + 1) / 2 through each minute
    direct = [TRACE_COLUMNS.index(name) for name in ("heater", "rhr_hx_discharge", "spray")]
    for k, action in enumerate(script):
        minute = noisy.record[1 + 60 * k : 61 + 60 * k, direct]
        np.testing.assert_allclose(minute, np.tile((action[2:] + 1.0) / 2.0, (60, 1)), rtol=1e-6)
    error = np.array(measured) - np.array(truth)
    assert error.shape == (8, 3)
    assert np.all(error != 0.0) and np.all(np.abs(error) < 5.0 * suites.SENSOR_SIGMA)


def test_plots_are_written_and_not_blank(tmp_path: Path) -> None:
    plan = suites.episodes("cooldown-a", 2, 0)
    eps = run_episodes(PIController(), plan.seeds, plan.options, record=True)
    records = [e.record for e in eps if e.record is not None]
    _not_blank(plots.operating_record(records[0], tmp_path / "rec.png", "PI"))
    _not_blank(plots.pt_diagram(records, tmp_path / "pt.png", ["a", "b"]))
    metrics = {"success_rate": 0.9, "success_ci95": [0.8, 0.95], "violation_rate": 0.05}
    _not_blank(
        plots.comparison(
            {"x": {"s1": metrics, "s2": metrics}, "y": {"s1": metrics, "s2": metrics}},
            tmp_path / "c.png",
        )
    )
    progress = tmp_path / "progress.csv"
    rows = ["episode,return,survival,pressure,level,temperature,constraint"]
    rows += [f"{i},{i * 10},{36},{i},{i},{i},0" for i in range(150)]
    progress.write_text("\n".join(rows) + "\n")
    _not_blank(plots.training_curves(progress, tmp_path / "curves.png"))


def test_report_needs_a_run_folder(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not an npprl train run folder"):
        write_report(tmp_path)


def test_the_reports_filter_note_names_the_gains_and_escapes_what_a_file_holds() -> None:
    from npprl.evaluation.report import _filter_note

    assert _filter_note([{"metrics": {}}]) == ""  # evaluated as it is: no note
    note = _filter_note([{"command_gain": 0.5}, {"command_gain": 0.5}, {}])
    assert "at gain 0.5 (" in note
    crafted = _filter_note([{"command_gain": "<script>alert(1)</script>"}, {"command_gain": [1]}])
    assert "<script>" not in crafted and "&lt;script&gt;" in crafted
    shipped = _filter_note(
        [
            {"suite": "tech-spec", "command_gain": 0.5, "temperature_ramp": 0.85},
            {"suite": "cooldown-a", "command_gain": 0.5, "cooling_interlock": True},
            {"suite": "<b>x</b>", "cooling_interlock": "yes"},  # not true: not named
        ]
    )
    assert "ramped at 0.85 of the limit" in shipped
    assert "interlock while cooling (<code>--cooling-interlock</code>) on cooldown-a." in shipped
    assert "<b>" not in shipped and "x</b>" not in shipped
