"""Ship a trained run's actor as the package's pretrained agent.

    python -m npprl.agents.ship runs/fast-seed0 [--name fast]

Copies RUN/actor/{actor.pt, actor.json} into ``npprl/agents/pretrained/NAME/``, exports
``actor.onnx`` from them (``npprl export``: the agent without PyTorch) and writes
``card.json`` next to them: the training command, seed, preset, wall time and the run's test
evaluation (from RUN/eval.json), so that the shipped weights say how they were made. Paths in
the recorded command that lie under the folder it is run from are written relative to it
(``sweeps/x``, not ``/home/me/npprl/sweeps/x``): the card says how to repeat the run from a
clone, and does not carry the trainer's home folder.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tomllib
from pathlib import Path
from typing import Any

from npprl.agents.actor import ActorPolicy
from npprl.agents.onnx_export import export
from npprl.registration import ENV_ID

PACKAGE_DIR = Path(__file__).parent / "pretrained"


def portable(command: str, base: Path) -> str:
    """``command`` with absolute paths under ``base`` written relative to it."""
    return command.replace(str(base.resolve()) + os.sep, "")


def _copy_json(source: Path, target: Path, key: str, base: Path) -> None:
    """``source`` to ``target``, its path field ``key`` made portable relative to ``base``."""
    data = json.loads(source.read_text())
    if isinstance(data.get(key), str):
        data[key] = portable(data[key], base)
    target.write_text(json.dumps(data, indent=2) + "\n")


def ship(run: Path, name: str = "fast", base: Path | None = None) -> Path:
    """Copy ``run``'s actor into the package as ``name``; paths relative to ``base`` (cwd)."""
    base = Path.cwd() if base is None else base
    actor = run / "actor"
    for required in (
        actor / "actor.pt",
        actor / "actor.json",
        run / "eval.json",
        run / "config.toml",
    ):
        if not required.exists():
            raise FileNotFoundError(f"{required} missing: is {run} a finished npprl train run?")
    target = PACKAGE_DIR / name
    target.mkdir(parents=True, exist_ok=True)
    shutil.copy2(actor / "actor.pt", target / "actor.pt")
    _copy_json(actor / "actor.json", target / "actor.json", "command", base)
    export(ActorPolicy.load(target), target / "actor.onnx")
    for file in ("values.json", "values.pt"):  # the value split (npprl fit-values), if fitted
        if not (actor / file).exists():  # never leave another agent's split beside this one
            (target / file).unlink(missing_ok=True)
        elif file == "values.json":  # it names the run it was fitted on
            _copy_json(actor / file, target / file, "run", base)
        else:
            shutil.copy2(actor / file, target / file)
    evaluation: dict[str, Any] = json.loads((run / "eval.json").read_text())
    with (run / "config.toml").open("rb") as fh:
        config = tomllib.load(fh)
    card = {
        "name": name,
        "environment": ENV_ID,
        "command": portable(config["command"], base),
        "seed": config["seed"],
        "versions": {k: config[k] for k in ("npprl", "stable_baselines3", "torch", "python")},
        "machine": config["machine"],
        "preset": config["preset"],
        "trained_transitions": evaluation["timesteps"],
        "selected_checkpoint_transitions": evaluation["actor"]["timesteps"],
        "train_wall_s": evaluation["state"]["wall_s"],
        "best_validation_success": evaluation.get("best_validation_success"),
        "test": evaluation["test"],
        "test_seeds": evaluation["test_seeds"],
    }
    (target / "card.json").write_text(json.dumps(card, indent=2) + "\n")
    return target


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--name", default="fast")
    args = parser.parse_args(argv)
    print(f"shipped {args.run} as {ship(args.run, args.name)}")


if __name__ == "__main__":
    main()
