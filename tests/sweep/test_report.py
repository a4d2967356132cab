"""The sweep report: IQM and mean with bootstrap intervals, profiles, probability of
improvement, curves; unfinished trials left out and named; deterministic; one HTML page."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest

pytest.importorskip("rliable", reason="the sweep extra (pip install -e '.[sweep]')")

from npprl.sweep import plan as plans
from npprl.sweep.report import write_report

GOOD = [0.9, 0.95, 0.97, 1.0, 0.93]
POOR = [0.2, 0.5, 0.35, 0.1, 0.4]


def _sweep(
    root: Path, her: tuple[str, ...] = ("future", "off"), seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
) -> plans.SweepPlan:
    variants = plans.variants_of(plans.parse_grid([], list(her)))
    plan = plans.SweepPlan("fast", seeds, variants, 10, 1)
    plans.save_plan(root, plan, ["npprl", "sweep"])
    for trial in plan.trials:
        scores = GOOD if trial.variant == "her-future" else POOR
        if trial.name == "her-off-seed4":
            continue  # unfinished
        run = root / "runs" / trial.name
        run.mkdir(parents=True)
        final = scores[trial.seed]
        (run / "eval.json").write_text(
            json.dumps({"test": {"success_rate": final}, "timesteps": 1000})
        )
        rows = [f"{t},{t / 10},{final * t / 1000}" for t in (250, 500, 750, 1000)]
        (run / "validation.csv").write_text("timesteps,wall_s,success_rate\n" + "\n".join(rows))
    return plan


@pytest.mark.timeout(120)
def test_report_ranks_with_intervals_and_names_the_unfinished(tmp_path: Path) -> None:
    _sweep(tmp_path)
    data = write_report(tmp_path, [], 10, reps=300)
    stats = data["statistics"]
    assert stats["runs"] == {"her-future": 5, "her-off": 4}
    assert stats["iqm"]["her-future"] > 0.9 > 0.5 > stats["iqm"]["her-off"]
    for variant in ("her-future", "her-off"):
        lo, hi = stats["iqm_ci"][variant]
        assert lo <= stats["iqm"][variant] <= hi
    assert stats["improvement"]["her-future > her-off"]["point"] == pytest.approx(1.0)
    assert stats["improvement"]["her-off > her-future"]["point"] == pytest.approx(0.0)
    profile = stats["profiles"]["her-off"]
    assert profile[0] == 1.0 and all(a >= b for a, b in itertools.pairwise(profile))
    text = (tmp_path / "report.md").read_text()
    assert "Unfinished (left out): her-off-seed4." in text
    assert "Fewer than 5 runs in her-off:" in text
    assert "| her-future | 5 | 95%" in text
    assert "| her-off | 3 | 10% |" in text  # per-seed row
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 3 and "<table>" in html
    for figure in ("aggregates", "profiles", "curves"):
        assert (tmp_path / "figures" / f"{figure}.png").stat().st_size > 1000
    first = (tmp_path / "report.json").read_text()
    write_report(tmp_path, [], 10, reps=300)
    assert (tmp_path / "report.json").read_text() == first  # seeded bootstrap


def test_report_of_a_sweep_with_nothing_finished(tmp_path: Path) -> None:
    plan = plans.SweepPlan("fast", (0,), {"base": {}}, 10, 1)
    plans.save_plan(tmp_path, plan, ["npprl", "sweep"])
    data = write_report(tmp_path, [], 10, reps=100)
    assert data["statistics"] is None
    assert "0 of 1 trials finished" in (tmp_path / "report.md").read_text()


@pytest.mark.timeout(120)
def test_sweeps_of_one_preset_pool_into_one_report(tmp_path: Path) -> None:
    """Seeds of a variant run in two sweeps count together; another sweep adds a variant;
    a (variant, seed) in two folders, or another preset, is refused in one line."""
    first, second, third = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    _sweep(first, ("future",), (0, 1, 2))
    _sweep(second, ("future",), (3, 4))
    _sweep(third, ("off",))
    data = write_report(first, [], 10, reps=300, more=[second, third])
    assert data["statistics"]["runs"] == {"her-future": 5, "her-off": 4}
    assert data["sweeps"] == [str(first), str(second), str(third)]
    pooled = (first / "report.md").read_text()
    # the same numbers as one sweep holding every trial
    _sweep(tmp_path / "one")
    whole = write_report(tmp_path / "one", [], 10, reps=300)
    assert data["statistics"]["iqm"] == whole["statistics"]["iqm"]
    assert f"Pooled from {first}, {second}, {third}." in pooled
    assert "Unfinished (left out): her-off-seed4." in pooled
    with pytest.raises(ValueError, match=r"her-future seed 3 is in both .*b and .*b"):
        write_report(first, [], 10, reps=100, more=[second, second])
    other = tmp_path / "d"
    plans.save_plan(other, plans.SweepPlan("paper", (9,), {"base": {}}, 10, 1), ["npprl"])
    with pytest.raises(ValueError, match=r"preset 'paper', but .*a has 'fast'"):
        write_report(first, [], 10, reps=100, more=[other])
