"""A sweep's plan: seeds and grids parsed with errors that name the value, variants named by
their values, the plan kept as JSON (no pickle), resumable only with the same options."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from npprl.sweep import plan as plans


def test_seeds_are_ranges_and_lists_without_repeats() -> None:
    assert plans.parse_seeds("0-3") == (0, 1, 2, 3)
    assert plans.parse_seeds("5,1-2,5") == (5, 1, 2)
    for bad in ("", "a", "3-1", "-1", "1.5"):
        with pytest.raises(ValueError, match="--seeds"):
            plans.parse_seeds(bad)
    with pytest.raises(ValueError, match="at most"):
        plans.parse_seeds("0-5000")


def test_grid_values_are_typed_by_the_preset_field() -> None:
    grid = plans.parse_grid(
        ["learning_rate=1e-3,3e-4", "actor-net=64x64,128x128", "observe_devices=true"],
        ["future", "off"],
    )
    assert grid == {
        "learning_rate": [1e-3, 3e-4],
        "actor_net": [(64, 64), (128, 128)],
        "observe_devices": [True],
        "her": ["future", "off"],
    }
    variants = plans.variants_of(grid)
    assert len(variants) == 8
    assert "learning_rate-0.001_actor_net-64x64_observe_devices-True_her-off" in variants
    assert plans.variants_of({}) == {"base": {}}


@pytest.mark.parametrize(
    ("items", "her", "message"),
    [
        (["batch_size=abc"], None, "batch_size=abc: need an integer"),
        (["her=sometimes"], None, "need one of future, paper, off"),
        (["no_such_field=1"], None, "not a preset field"),
        (["learning_rate"], None, "need FIELD=V1,V2"),
        (["gamma=0.9", "gamma=0.8"], None, "given twice"),
        (["her=off"], ["future"], "give one"),
        (["observe_devices=maybe"], None, "true or false"),
    ],
)
def test_bad_grid_is_refused_naming_the_value(
    items: list[str], her: list[str] | None, message: str
) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        plans.parse_grid(items, her)


def test_invalid_variant_is_refused_before_anything_runs() -> None:
    plan = plans.SweepPlan("fast", (0,), {"lr-2": {"learning_rate": 2.0}}, 10, 1)
    with pytest.raises(ValueError, match=r"variant lr-2: .*learning_rate = 2\.0"):
        plan.check()


def test_plan_round_trips_through_json(tmp_path: Path) -> None:
    variants = plans.variants_of(plans.parse_grid(["actor_net=64x64"], ["future", "off"]))
    plan = plans.SweepPlan("fast", (0, 1), variants, 5, 2)
    plans.save_plan(tmp_path, plan, ["npprl", "sweep"])
    loaded = plans.load_plan(tmp_path)
    assert loaded == plan
    assert [t.name for t in loaded.trials] == [
        "actor_net-64x64_her-future-seed0",
        "actor_net-64x64_her-future-seed1",
        "actor_net-64x64_her-off-seed0",
        "actor_net-64x64_her-off-seed1",
    ]
    trial = loaded.trials[2]
    assert loaded.preset_for(trial).her == "off"
    assert loaded.preset_for(trial).actor_net == (64, 64)
    assert not plans.finished(tmp_path, trial)
    (tmp_path / "runs" / trial.name).mkdir(parents=True)
    (tmp_path / "runs" / trial.name / "eval.json").write_text("{}")
    assert plans.finished(tmp_path, trial)


def test_a_damaged_plan_is_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"no sweep\.json"):
        plans.load_plan(tmp_path)
    (tmp_path / "sweep.json").write_text('{"version": 1}')
    with pytest.raises(ValueError, match="damaged"):
        plans.load_plan(tmp_path)
    (tmp_path / "sweep.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="not an object"):
        plans.load_plan(tmp_path)


def test_a_plan_keeps_its_preset_when_the_code_changes_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from npprl.agents import presets

    plan = plans.SweepPlan("fast", (0,), {"her-off": {"her": "off"}}, 10, 1)
    plans.save_plan(tmp_path, plan, ["npprl", "sweep"])
    monkeypatch.setitem(presets.PRESETS, "fast", presets.FAST.replace(gamma=0.5))
    loaded = plans.load_plan(tmp_path)
    assert loaded.preset_for(loaded.trials[0]).gamma == presets.FAST.gamma  # as planned
    assert loaded.preset_for(loaded.trials[0]).her == "off"
    assert plans.SweepPlan("fast", (0,), {"base": {}}, 10, 1).base_preset.gamma == 0.5  # new


def _version_1(plan: plans.SweepPlan) -> dict[str, object]:
    """sweep.json as npprl 0.4 wrote it: the preset's name, not the preset."""
    data = plan.to_dict()
    del data["base"]
    return {**data, "version": 1}


def test_a_version_1_plan_means_the_presets_of_its_time(tmp_path: Path) -> None:
    import json

    from npprl.agents.presets import FAST

    variants = {
        "her-paper": {"her": "paper"},
        "task-wide_her-paper": {"task": "wide", "her": "paper"},
    }
    (tmp_path / "sweep.json").write_text(
        json.dumps(_version_1(plans.SweepPlan("fast", (0,), variants, 10, 1)))
    )
    loaded = plans.load_plan(tmp_path)
    by_variant = {t.variant: loaded.preset_for(t) for t in loaded.trials}
    # npprl 0.4's fast: HER future on the whole task, no smoothness; a variant changes that,
    # not today's fast
    fast_05 = FAST.replace(smooth_temporal=0.0, smooth_spatial=0.0)  # 0.6 made fast smooth
    assert loaded.base_preset == fast_05.replace(her="future", task="whole")
    assert by_variant["her-paper"] == fast_05.replace(task="whole")
    assert by_variant["task-wide_her-paper"] == fast_05
    data = {**_version_1(plans.SweepPlan("fast", (0,), {"base": {}}, 10, 1)), "preset": "mine"}
    (tmp_path / "sweep.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="version 1, preset 'mine': its presets were fast, paper"):
        plans.load_plan(tmp_path)


def test_a_resume_after_the_preset_changed_trains_what_was_planned(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    from npprl.agents.presets import FAST
    from npprl.cli import main
    from npprl.sweep import run

    ran: list[plans.SweepPlan] = []
    monkeypatch.setattr(run, "run_sweep", lambda out, plan, *a, **k: ran.append(plan) or {})
    out = tmp_path / "sweep"
    out.mkdir()
    old = plans.SweepPlan("fast", (0, 1), {"her-off": {"her": "off"}}, 100, 1)
    (out / "sweep.json").write_text(json.dumps(_version_1(old)))
    argv = ["sweep", "--seeds", "0-1", "--her", "off", "--out", str(out), "--resume"]
    assert main([*argv, "--address", "127.0.0.1:1"]) == 0
    assert "has changed since" in capsys.readouterr().err
    (plan,) = ran
    fast_05 = FAST.replace(smooth_temporal=0.0, smooth_spatial=0.0)  # 0.6 made fast smooth
    assert plan.preset_for(plan.trials[0]) == fast_05.replace(her="off", task="whole")
    saved = json.loads((out / "sweep.json").read_text())
    assert saved["version"] == plans.PLAN_VERSION and saved["base"]["task"] == "whole"
    # other options are still refused, and nothing is trained
    assert main(["sweep", "--seeds", "0-2", "--her", "off", "--out", str(out), "--resume"]) == 2
    assert len(ran) == 1


def test_version_1_fast_is_the_preset_npprl_0_4_recorded() -> None:
    """V1_PRESETS is derived from today's fast; the record of npprl 0.4's HER-future sweep
    holds that preset as it was, field for field: a later change to fast that forgets to
    keep version-1 plans' meaning fails here."""
    import json

    from npprl.agents.presets import TrainPreset

    record = Path(__file__).parents[2] / "docs" / "records" / "her-future-0.4.json"
    recorded = TrainPreset.from_dict(json.loads(record.read_text())["presets"]["her-future"])
    assert plans.V1_PRESETS["fast"] == recorded
