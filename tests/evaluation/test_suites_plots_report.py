from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from npprl.baselines.pi import PIController
from npprl.envs.rollout import run_episodes
from npprl.evaluation import plots, suites
from npprl.evaluation.report import write_report
from npprl.plant import PlantParams


def _not_blank(path: Path) -> None:
    image = mpimg.imread(path)
    assert image.shape[0] > 200 and image.shape[1] > 200
    assert image[..., :3].std() > 0.05  # real content, not an empty canvas


def test_robustness_suite_perturbs_within_the_stated_ranges() -> None:
    plan = suites.episodes("robustness", 200, seed=0)
    base = PlantParams()
    p = np.array(
        [
            [
                o["plant_params"][k]
                for k in ("rcp_heat_w", "decay_heat_w", "rhr_ua_w_per_k", "spray_max_kg_s")
            ]
            for o in plan.options
        ]
    )
    ratio = p / np.array(
        [base.rcp_heat_w, base.decay_heat_w, base.rhr_ua_w_per_k, base.spray_max_kg_s]
    )
    assert ratio[:, 0].min() >= 0.8 and ratio[:, 0].max() <= 1.2
    assert ratio[:, 1].min() >= 0.5 and ratio[:, 1].max() <= 2.0
    assert ratio[:, 2].min() >= 0.8 and ratio[:, 3].max() <= 1.2
    assert plan.sensor_sigma is not None
    again = suites.episodes("robustness", 200, seed=0)
    assert again.options == plan.options
    with pytest.raises(ValueError, match="unknown suite"):
        suites.episodes("nowhere", 1, 0)


def test_noisy_sensors_fool_the_controller_not_the_plant() -> None:
    seen: list[np.ndarray] = []

    def spy(obs: dict[str, np.ndarray]) -> np.ndarray:
        seen.append(obs["achieved_goal"].copy())
        return np.zeros((len(obs["achieved_goal"]), 5), dtype=np.float32)

    noisy = suites.NoisySensors(spy, suites.SENSOR_SIGMA, seed=0)
    clean_eps = run_episodes(lambda o: np.zeros((1, 5), np.float32), [3], max_steps=5)
    noisy_eps = run_episodes(noisy, [3], max_steps=5)
    assert clean_eps[0].final_info["pressure_kgcm2"] == noisy_eps[0].final_info["pressure_kgcm2"]
    truth = (np.array([noisy_eps[0].final_info["pressure_kgcm2"]]) - 27.5) / 7.5
    assert abs(seen[-1][0, 0] - truth[0]) > 1e-6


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
