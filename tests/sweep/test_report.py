"""The sweep report: IQM and mean with bootstrap intervals, profiles, probability of
improvement, curves; unfinished trials left out and named; deterministic; one HTML page."""

from __future__ import annotations

import itertools
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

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
        _result(root / "runs" / trial.name, scores[trial.seed])
    return plan


def _result(run: Path, final: float, episodes: int = 10) -> None:
    run.mkdir(parents=True, exist_ok=True)
    test = {"success_rate": final, "episodes": float(episodes)}
    (run / "eval.json").write_text(json.dumps({"test": test, "timesteps": 1000}))
    rows = [f"{t},{t / 10},{final * t / 1000}" for t in (250, 500, 750, 1000)]
    (run / "validation.csv").write_text("timesteps,wall_s,success_rate\n" + "\n".join(rows))


def _train_run(run: Path, seed: int, final: float, episodes: int = 10, **changes: object) -> Path:
    """A run folder as ``npprl train`` leaves it (config.toml, eval.json, validation.csv)."""
    from npprl.agents.presets import get
    from npprl.agents.training import _config_toml

    run.mkdir(parents=True)
    preset = get("fast").replace(**changes)
    (run / "config.toml").write_text(_config_toml(preset, seed, ["npprl", "train"]))
    _result(run, final, episodes)
    return run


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
    assert stats["by_task"]["her-future"]["test"]["iqm"] == stats["iqm"]["her-future"]
    assert stats["by_task"]["her-off"]["test"]["runs"] == 4
    by_task = stats["improvement_by_task"]["her-future > her-off"]["test"]
    assert by_task["point"] == pytest.approx(1.0)  # one task: the same as over all tasks
    profile = stats["profiles"]["her-off"]
    assert profile[0] == 1.0 and all(a >= b for a, b in itertools.pairwise(profile))
    text = (tmp_path / "report.md").read_text()
    assert "Unfinished (left out): her-off-seed4." in text
    assert "Fewer than 5 runs in her-off:" in text
    assert "| her-future | 5 | 95%" in text
    assert "| her-off | 3 | 10% |" in text  # per-seed row
    assert "| test | 95% [" in text  # per-task IQM
    assert "| test | 1.00 [1.00, 1.00] |" in text  # per-task P(her-future > her-off)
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


@pytest.mark.timeout(120)
def test_train_runs_pool_as_seeds_of_the_variant_they_match(tmp_path: Path) -> None:
    """An ``npprl train`` run folder counts as a seed of the variant whose preset it was
    trained with; one that matches none, was tested on other episodes, repeats a seed or
    comes first is refused, naming why."""
    sweep = tmp_path / "sweep"
    _sweep(sweep, ("future", "off"), (0, 1, 2))
    runs = tmp_path / "runs"
    extra = [
        _train_run(runs / "a", 3, GOOD[3], her="future"),
        _train_run(runs / "b", 4, GOOD[4], her="future"),
        _train_run(runs / "c", 3, POOR[3], her="off"),
    ]
    data = write_report(sweep, [], 10, reps=300, more=extra)
    assert data["statistics"]["runs"] == {"her-future": 5, "her-off": 4}
    assert data["scores"]["her-future"]["4"] == {"test": GOOD[4]}
    assert data["scores"]["her-off"]["3"] == {"test": POOR[3]}
    _sweep(tmp_path / "one", ("future", "off"), (0, 1, 2, 3, 4))
    whole = write_report(tmp_path / "one", [], 10, reps=300)
    assert data["statistics"]["iqm"]["her-future"] == whole["statistics"]["iqm"]["her-future"]

    other = _train_run(runs / "gamma", 7, 0.5, her="future", gamma=0.9)
    with pytest.raises(ValueError, match=r"matches no pooled variant.*gamma \(run 0\.9"):
        write_report(sweep, [], 10, reps=100, more=[other])
    fewer = _train_run(runs / "fewer", 8, 0.5, episodes=30, her="future")
    with pytest.raises(ValueError, match="tested on 30 episodes, the sweeps on 10"):
        write_report(sweep, [], 10, reps=100, more=[fewer])
    again = _train_run(runs / "again", 1, 0.5, her="future")
    with pytest.raises(ValueError, match=r"her-future seed 1 is in both .*sweep and .*again"):
        write_report(sweep, [], 10, reps=100, more=[again])
    with pytest.raises(FileNotFoundError, match=r"no sweep\.json"):
        write_report(extra[0], [], 10, reps=100, more=[sweep])


@pytest.mark.timeout(120)
def test_a_report_json_pools_as_a_score_record_when_its_runs_are_gone(tmp_path: Path) -> None:
    """report.json is a score record: pooled after its run folders are deleted it gives the
    report the folders gave; one trained with another preset, tested otherwise, run on other
    suite episodes, missing a task or counted twice is refused, naming why."""
    first, second = tmp_path / "a", tmp_path / "b"
    _sweep(first, seeds=(0, 1, 2))
    _sweep(second, seeds=(3, 4))
    folders = write_report(second, [], 10, reps=300, more=[first])
    write_report(first, [], 10, reps=300)
    shutil.rmtree(first / "runs")
    record = first / "report.json"
    from_record = write_report(second, [], 10, reps=300, more=[record])
    for key in ("scores", "curves", "variants", "presets", "statistics"):
        assert from_record[key] == folders[key], key
    assert from_record["statistics"]["runs"] == {"her-future": 5, "her-off": 4}
    assert from_record["curves"]["her-off"]["1"] == {
        str(t): POOR[1] * t / 1000 for t in (250, 500, 750, 1000)
    }
    with pytest.raises(ValueError, match=r"her-future seed 3 is in both .*b and .*b"):
        write_report(second, [], 10, reps=100, more=[second / "report.json"])

    def altered(name: str, change: Callable[[dict[str, Any]], None]) -> Path:
        data = json.loads(record.read_text())
        change(data)
        path = tmp_path / name
        path.write_text(json.dumps(data))
        return path

    def other_preset(data: dict[str, Any]) -> None:
        data["presets"]["her-off"]["batch_size"] = 17

    with pytest.raises(ValueError, match=r"'her-off' was trained .*batch_size \(record 17"):
        write_report(second, [], 10, reps=100, more=[altered("p.json", other_preset)])
    with pytest.raises(ValueError, match="tested on 30 episodes, the sweeps on 10"):
        write_report(
            second, [], 10, reps=100, more=[altered("t.json", lambda d: d.update(test_episodes=30))]
        )

    def bad_score(data: dict[str, Any]) -> None:
        data["scores"]["her-off"]["0"]["test"] = "high"

    with pytest.raises(ValueError, match=r"p2\.json: her-off seed '0': could not convert"):
        write_report(second, [], 10, reps=100, more=[altered("p2.json", bad_score)])
    with pytest.raises(ValueError, match="not a score record"):
        write_report(second, [], 10, reps=100, more=[altered("s.json", lambda d: d.pop("schema"))])
    # a suite the record's runs did not play, or played on other episodes
    empty = tmp_path / "empty"
    plans.save_plan(
        empty, plans.SweepPlan("fast", (9,), {"her-future": {"her": "future"}}, 10, 1), ["npprl"]
    )
    with pytest.raises(ValueError, match=r"her-future-seed0 has no score for paper-heatup"):
        write_report(empty, ["paper-heatup"], 10, reps=100, more=[record])
    with pytest.raises(ValueError, match=r"ran 10 episodes from seed 20000000, this report 50"):
        write_report(empty, ["paper-heatup"], 50, reps=100, more=[record])


def test_suite_results_of_make_evaluate_are_reused_only_when_alike(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A RUN/evaluation/SUITE.json with the report's protocol counts as it is; one with the
    shield, a command filter, other episodes or another controller is evaluated again."""
    import npprl.evaluation.run as evaluation
    from npprl.protocol import EVALUATION_SEED

    plan = _sweep(tmp_path, ("future",), (0, 1, 2, 3, 4))
    asked: list[str] = []

    def fake(controller: str, suite: str, n: int, seed: int) -> dict[str, object]:
        asked.append(Path(controller).parent.name)
        return {"metrics": {"success_rate": 0.25, "episodes": n}}

    monkeypatch.setattr(evaluation, "evaluate", fake)
    alike = {
        "schema": evaluation.SCHEMA,
        "suite": "table1",
        "seed": EVALUATION_SEED,
        "metrics": {"success_rate": 0.75, "episodes": 10},
    }
    for seed, trial in enumerate(plan.trials):
        run = tmp_path / "runs" / trial.name
        result = {**alike, "controller": str(run if seed % 2 else run / "actor")}
        if seed == 1:
            result["controller"] = str(tmp_path / "elsewhere")
        elif seed == 2:
            result["metrics"] = {"success_rate": 0.75, "episodes": 20}
        elif seed == 3:
            result["shield"] = {"interventions": 0}
        elif seed == 4:
            result["command_gain"] = 0.5
        (run / "evaluation").mkdir()
        (run / "evaluation" / "table1.json").write_text(json.dumps(result))
    data = write_report(tmp_path, ["table1"], 10, reps=100)
    got = {seed: s["table1"] for seed, s in data["scores"]["her-future"].items()}
    assert got == {"0": 0.75, "1": 0.25, "2": 0.25, "3": 0.25, "4": 0.25}
    assert sorted(asked) == [f"her-future-seed{k}" for k in (1, 2, 3, 4)]
    asked.clear()
    write_report(tmp_path, ["table1"], 10, reps=100)
    assert asked == []  # kept in sweep-table1-10.json
