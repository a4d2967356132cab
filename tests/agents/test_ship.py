"""Shipping a run as the package's agent: what the card and the files say."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from npprl.agents import ship as ship_module
from npprl.agents.pretrained import pretrained_card, pretrained_dir
from npprl.deploy import load_onnx
from tests.tolerances import ACTION_ATOL


def _finished_run(root: Path, values: bool = False) -> Path:
    """A run folder as a sweep trial leaves it, with the shipped agent's weights (and its
    value split, fitted on this run, with ``values``)."""
    run = root / "sweeps" / "wide" / "runs" / "seed0"
    (run / "actor").mkdir(parents=True)
    command = f"npprl sweep trial seed0 (sweep {root / 'sweeps' / 'wide'})"
    shutil.copy2(pretrained_dir() / "actor.pt", run / "actor" / "actor.pt")
    card = json.loads((pretrained_dir() / "actor.json").read_text())
    card.pop("command_gain", None)  # the run's own actor: the filter is added when shipped
    card.pop("temperature_ramp", None)  # and so is the ramp
    card.pop("cooling_interlock", None)  # and the interlock
    (run / "actor" / "actor.json").write_text(json.dumps({**card, "command": command}))
    source = pretrained_card()
    config = {k: source["versions"][k] for k in ("npprl", "stable_baselines3", "torch", "python")}
    lines = [f"command = {json.dumps(command)}", "seed = 0", 'machine = "x86_64, 2 cores"']
    lines += [f"{k} = {json.dumps(v)}" for k, v in config.items()]
    lines += ["[preset]", 'name = "fast"', 'task = "wide"']
    (run / "config.toml").write_text("\n".join(lines) + "\n")
    evaluation = {
        "timesteps": 440_000,
        "actor": {"timesteps": 400_000},
        "state": {"wall_s": 1488.0},
        "best_validation_success": 1.0,
        "test": source["test"],
        "test_seeds": source["test_seeds"],
    }
    (run / "eval.json").write_text(json.dumps(evaluation))
    if values:
        split = json.loads((pretrained_dir() / "values.json").read_text())
        (run / "actor" / "values.json").write_text(json.dumps({**split, "run": str(run)}))
        shutil.copy2(pretrained_dir() / "values.pt", run / "actor" / "values.pt")
    return run


def test_the_card_records_paths_relative_to_the_clone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = _finished_run(tmp_path, values=True)
    monkeypatch.setattr(ship_module, "PACKAGE_DIR", tmp_path / "package")
    target = ship_module.ship(run, "trial", base=tmp_path)
    card = json.loads((target / "card.json").read_text())
    assert card["command"] == "npprl sweep trial seed0 (sweep sweeps/wide)"
    assert card["seed"] == 0 and card["preset"]["task"] == "wide"
    assert card["selected_checkpoint_transitions"] == 400_000
    actor = json.loads((target / "actor.json").read_text())
    assert actor["command"] == card["command"]
    # the ONNX file's metadata is the rewritten actor card: no absolute path anywhere
    assert load_onnx(target / "actor.onnx").card.provenance["command"] == card["command"]
    values = json.loads((target / "values.json").read_text())
    assert values["run"] == "sweeps/wide/runs/seed0" and (target / "values.pt").exists()
    for file in ("card.json", "actor.json", "actor.onnx", "values.json"):
        assert str(tmp_path).encode() not in (target / file).read_bytes(), file
    # shipped again from a run without a split: the old one does not stay beside it
    ship_module.ship(_finished_run(tmp_path / "other"), "trial", base=tmp_path)
    assert not (target / "values.json").exists() and not (target / "values.pt").exists()


def test_a_path_outside_the_clone_is_kept_as_it_is(tmp_path: Path) -> None:
    command = "npprl train --preset fast --seed 0 --out /elsewhere/runs/a"
    assert ship_module.portable(command, tmp_path) == command
    inside = f"npprl train --out {tmp_path.resolve()}/runs/a"
    assert ship_module.portable(inside, tmp_path) == "npprl train --out runs/a"


def test_shipping_an_unfinished_run_says_what_is_missing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ship_module, "PACKAGE_DIR", tmp_path / "package")
    run = _finished_run(tmp_path)
    (run / "eval.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"eval\.json missing"):
        ship_module.ship(run, "trial", base=tmp_path)
    assert not (tmp_path / "package").exists()  # nothing half-shipped


def test_a_command_filter_can_be_built_into_the_shipped_actor(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--command-gain``: the shipped actor is the run's network with the filter, in
    PyTorch and ONNX alike; the card says the run's test was of the network alone."""
    import numpy as np

    from npprl.agents.actor import ActorPolicy
    from npprl.envs.heatup import HeatupEnv

    run = _finished_run(tmp_path)
    monkeypatch.setattr(ship_module, "PACKAGE_DIR", tmp_path / "package")
    plain = ship_module.ship(run, "plain", base=tmp_path)
    filtered = ship_module.ship(run, "filtered", base=tmp_path, command_gain=0.5)
    card = json.loads((filtered / "card.json").read_text())
    assert card["command_gain_added_at_ship"] == 0.5 and "network alone" in card["test_of"]
    assert "command_gain_added_at_ship" not in json.loads((plain / "card.json").read_text())
    assert json.loads((filtered / "actor.json").read_text())["command_gain"] == 0.5
    assert (filtered / "actor.pt").read_bytes() == (plain / "actor.pt").read_bytes()
    a, b = ActorPolicy.load(plain), ActorPolicy.load(filtered)
    env = HeatupEnv(observe_devices=True, observe_rate_limit=True)
    obs, _ = env.reset(seed=3)
    raw, _ = a.predict(obs, deterministic=True)
    out, _ = b.predict(obs, deterministic=True)
    column = env.config.observation_names.index("charging_position")
    here = 2.0 * obs["observation"][column : column + 5] - 1.0
    assert np.allclose(out, here + 0.5 * (raw - here), atol=1e-6)
    onnx = load_onnx(filtered / "actor.onnx")
    assert np.allclose(onnx.predict(obs)[0], out, rtol=0, atol=ACTION_ATOL)


@pytest.mark.parametrize(
    ("gain", "card", "message"),
    [
        (0.0, {}, r"command_gain = 0.0"),
        (0.5, {"command_gain": 0.5}, r"trained with its own command filter \(command_gain = 0.5\)"),
        (0.5, {"observe_devices": False, "observation_dim": 9}, r"command_gain"),
    ],
)
def test_a_bad_ship_command_gain_is_refused_before_anything_is_written(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    gain: float,
    card: dict,
    message: str,  # type: ignore[type-arg]
) -> None:
    run = _finished_run(tmp_path)
    path = run / "actor" / "actor.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), **card}))
    monkeypatch.setattr(ship_module, "PACKAGE_DIR", tmp_path / "package")
    with pytest.raises(ValueError, match=message):
        ship_module.ship(run, "trial", base=tmp_path, command_gain=gain)
    assert not (tmp_path / "package").exists()


def test_the_ship_command_says_what_is_wrong_without_a_traceback(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(ship_module, "PACKAGE_DIR", tmp_path / "package")
    with pytest.raises(SystemExit):
        ship_module.main([str(tmp_path / "nowhere"), "--command-gain", "0.5"])
    assert "actor.pt missing" in capsys.readouterr().err
    run = _finished_run(tmp_path)
    with pytest.raises(SystemExit):
        ship_module.main([str(run), "--command-gain", "2"])
    assert "command_gain = 2.0: allowed range is [0.01, 1.0]" in capsys.readouterr().err
    assert not (tmp_path / "package").exists()


def test_a_temperature_ramp_can_be_shipped_with_the_actor(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--temperature-ramp``: the card carries it, the network is the run's, and a bad one
    is refused before anything is written."""
    from npprl.agents.actor import ActorPolicy

    run = _finished_run(tmp_path)
    monkeypatch.setattr(ship_module, "PACKAGE_DIR", tmp_path / "package")
    with pytest.raises(ValueError, match=r"temperature ramp = 0\.0"):
        ship_module.ship(run, "trial", base=tmp_path, temperature_ramp=0.0)
    assert not (tmp_path / "package").exists()
    plain = ship_module.ship(run, "plain", base=tmp_path, command_gain=0.5)
    target = ship_module.ship(run, "ramped", base=tmp_path, command_gain=0.5, temperature_ramp=0.85)
    assert json.loads((target / "card.json").read_text())["temperature_ramp_added_at_ship"] == 0.85
    assert ActorPolicy.load(target).temperature_ramp == 0.85
    assert ActorPolicy.load(plain).temperature_ramp is None
    assert (target / "actor.pt").read_bytes() == (plain / "actor.pt").read_bytes()
    assert load_onnx(target / "actor.onnx").temperature_ramp == 0.85


def test_a_cooling_interlock_can_be_shipped_with_the_actor(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--cooling-interlock``: the card, the actor and its ONNX graph carry it; the network
    is the run's."""
    from npprl.agents.actor import ActorPolicy

    run = _finished_run(tmp_path)
    monkeypatch.setattr(ship_module, "PACKAGE_DIR", tmp_path / "package")
    plain = ship_module.ship(run, "plain", base=tmp_path, command_gain=0.5)
    target = ship_module.ship(
        run, "locked", base=tmp_path, command_gain=0.5, cooling_interlock=True
    )
    assert json.loads((target / "card.json").read_text())["cooling_interlock_added_at_ship"]
    assert "cooling_interlock_added_at_ship" not in json.loads((plain / "card.json").read_text())
    assert ActorPolicy.load(target).actor.cooling_interlock
    assert not ActorPolicy.load(plain).actor.cooling_interlock
    assert (target / "actor.pt").read_bytes() == (plain / "actor.pt").read_bytes()
    assert load_onnx(target / "actor.onnx").cooling_interlock
    assert not load_onnx(plain / "actor.onnx").cooling_interlock
