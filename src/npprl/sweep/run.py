"""Run a sweep's trials on Ray Tune: one ``npprl train`` run per trial, on this machine (Ray
started inside the process, bound to loopback) or on a running Ray cluster (``address``).

Fault tolerance is two-layered. Tune retries a trial whose worker died (``max_failures``);
the retried trial finds its run folder's last checkpoint (npprl writes one every
``checkpoint_every_s`` with the replay buffer, and at each validation) and resumes from it,
as ``npprl train --resume`` does. A trial that died before its first checkpoint starts
again, its partial folder moved to ``incomplete/`` (nothing is deleted).

``--resume`` runs the trials without a result (no ``eval.json``), each from its own last
checkpoint; a finished trial is never trained again. It starts a new Tune experiment over
them rather than ``Tuner.restore``: Tune's experiment state holds cloudpickle files
(``tuner.pkl``), and npprl reads no file from a run or sweep folder that can run code. The
sweep's state is its own JSON (``sweep.json``, ``trials/``) and the run folders.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path
from typing import Any

from npprl.files import read_json_object, write_text_atomically
from npprl.sweep.plan import SweepPlan, Trial, finished, load_plan

TUNE_DIR = "tune"


def _attempts_path(root: Path, trial: Trial) -> Path:
    return root / "trials" / f"{trial.name}.json"


def _note_attempt(root: Path, trial: Trial, **fields: Any) -> int:
    """Record this attempt of ``trial`` (its process and node) in trials/TRIAL.json; the
    attempt's number (1 for the first)."""
    path = _attempts_path(root, trial)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = read_json_object(path) or {"trial": trial.name, "attempts": []}
    attempts: list[dict[str, Any]] = data["attempts"]
    if fields.get("status") == "started":
        attempts.append(fields)
    elif attempts:
        attempts[-1].update(fields)
    write_text_atomically(path, json.dumps(data, indent=1) + "\n")
    return len(attempts)


def trial_main(config: dict[str, Any]) -> None:
    """One trial, inside a Ray worker: train (or resume) its run folder, report its test."""
    import torch as th
    from ray import tune

    from npprl.agents.run_folder import RunFolder
    from npprl.agents.training import train

    root = Path(config["root"])
    plan = load_plan(root)
    trial = next(t for t in plan.trials if t.name == config["trial"])
    th.set_num_threads(int(config["threads"]))
    out = root / "runs" / trial.name
    run = RunFolder(out)
    # a checkpoint is whole once its state.json is written (the last of its files): a
    # worker killed while saving its first one left weights without it, and starts anew
    resume = run.last.is_file() and run.state.is_file()
    attempt = _note_attempt(
        root,
        trial,
        status="started",
        pid=os.getpid(),
        node=socket.gethostname(),
        started=time.time(),
        from_checkpoint=resume,
    )
    if not finished(root, trial):
        if not resume and out.exists() and any(out.iterdir()):
            aside = root / "incomplete" / f"{trial.name}-attempt{attempt - 1}"
            aside.parent.mkdir(parents=True, exist_ok=True)
            out.rename(aside)
        command = ["npprl", "sweep", "trial", trial.name, f"(sweep {root})"]
        result = train(
            plan.preset_for(trial),
            trial.seed,
            out,
            resume=resume,
            show_progress=False,
            test_episodes=plan.test_episodes,
            command=command,
            checkpoint_every_s=float(config["checkpoint_every_s"]),
        )
        if result["interrupted"]:
            _note_attempt(root, trial, status="interrupted", ended=time.time())
            raise RuntimeError(f"trial {trial.name} interrupted at {result['timesteps']} steps")
    data = read_json_object(RunFolder(out).eval_json) or {}
    test = data.get("test", {})
    _note_attempt(root, trial, status="finished", ended=time.time())
    tune.report(
        {
            "success_rate": float(test.get("success_rate", float("nan"))),
            "violation_rate": float(test.get("violation_rate", float("nan"))),
            "timesteps": int(data.get("timesteps", 0)),
        }
    )


def run_sweep(
    root: Path,
    plan: SweepPlan,
    address: str | None,
    checkpoint_every_s: float = 300.0,
    max_failures: int = 3,
    threads: int = 1,
) -> dict[str, Any]:
    """Run every unfinished trial of ``plan`` (saved in ``root``) on Ray Tune, each with
    ``threads`` torch threads (the plan's CPUs per trial are what Ray reserves for it); the
    trials' states at the end."""
    import ray
    from ray import tune

    root = root.resolve()
    if address:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    else:  # this machine only, on loopback
        ray.init(
            num_cpus=os.cpu_count() or 1,
            include_dashboard=False,
            log_to_driver=False,
            _node_ip_address="127.0.0.1",
        )
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if cpus < plan.cpus_per_trial:
            raise ValueError(
                f"--cpus-per-trial {plan.cpus_per_trial}: the Ray cluster has {cpus:g} CPUs"
            )
        trainable = tune.with_resources(trial_main, {"cpu": plan.cpus_per_trial})
        todo = [t.name for t in plan.trials if not finished(root, t)]
        if not todo:
            return summary(root, plan)
        space = {
            "root": str(root),
            "trial": tune.grid_search(todo),
            "threads": threads,
            "checkpoint_every_s": checkpoint_every_s,
        }
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            run_config=tune.RunConfig(
                name=f"{TUNE_DIR}-{time.strftime('%Y%m%d-%H%M%S')}",
                storage_path=str(root / TUNE_DIR),
                failure_config=tune.FailureConfig(max_failures=max_failures),
                verbose=0,
            ),
        )
        tuner.fit()
    finally:
        ray.shutdown()
    return summary(root, plan)


def summary(root: Path, plan: SweepPlan) -> dict[str, Any]:
    """Per trial: finished or not, and how many attempts it took."""
    out: dict[str, Any] = {}
    for trial in plan.trials:
        attempts = (read_json_object(_attempts_path(root, trial)) or {}).get("attempts", [])
        out[trial.name] = {"finished": finished(root, trial), "attempts": len(attempts)}
    return out
