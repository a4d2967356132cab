"""SAC (+ HER) training on the batched heat-up environment: a thin layer over SB3 that adds
what it lacks here: presets, validation, per-episode reward terms, atomic checkpoints
(periodic, and weights-only: reading one never runs code), resume, clean interruption, and
an exported actor."""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3 import SAC, HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv
from tqdm import tqdm

import npprl
from npprl.agents import checkpoints
from npprl.agents.actor import ActorPolicy
from npprl.agents.buffers import PaperHerReplayBuffer
from npprl.agents.networks import GoalDeviationExtractor, TwoChannelSACPolicy
from npprl.agents.presets import TrainPreset
from npprl.envs import mdp
from npprl.envs.rollout import run_episodes, summarize
from npprl.envs.vector import HeatupVecEnv
from npprl.protocol import TEST_SEED, VALIDATION_SEED

CHECKPOINT_EVERY_S = 600.0
"""Wall-clock seconds between periodic checkpoints (model and replay buffer)."""
PROGRESS_COLUMNS = (
    "episode",
    "timesteps",
    "wall_s",
    "env",
    "length",
    "return",
    *mdp.REWARD_TERMS,
    "is_success",
    "violation",
)


@dataclass(frozen=True)
class RunDir:
    root: Path

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def last(self) -> Path:
        return self.checkpoints / "last.pt"

    @property
    def best(self) -> Path:
        return self.checkpoints / "best.pt"

    @property
    def buffer(self) -> Path:
        return self.checkpoints / "replay_buffer.npz"

    @property
    def progress(self) -> Path:
        return self.root / "progress.csv"

    @property
    def validation(self) -> Path:
        return self.root / "validation.csv"

    @property
    def state(self) -> Path:
        return self.checkpoints / "state.json"


def _graceful_sigint(monitor: TrainMonitor) -> Any:
    """The first Ctrl-C asks the monitor to stop at the next step (SB3 then leaves ``learn``
    cleanly), wherever the signal lands, a finaliser included, where a KeyboardInterrupt
    would be swallowed; a second Ctrl-C interrupts at once. Returns the handler to restore
    (None off the main thread, where signals cannot be set)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.getsignal(signal.SIGINT)

    def request_stop(signum: int, frame: Any) -> None:
        monitor.stop_requested = True
        signal.signal(signal.SIGINT, previous)

    signal.signal(signal.SIGINT, request_stop)
    return previous


def _atomic_save_model(model: SAC, path: Path) -> None:
    tmp = path.with_name(path.stem + ".tmp.zip")
    model.save(tmp)
    os.replace(tmp, path)


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def build_model(preset: TrainPreset, env: VecEnv, seed: int, tensorboard: Path | None) -> SAC:
    policy: Any = TwoChannelSACPolicy if preset.critic == "two-channel" else "MultiInputPolicy"
    buffer_kwargs: dict[str, Any] = {}
    buffer_class: Any = None
    if preset.her != "off":
        buffer_class = PaperHerReplayBuffer if preset.her == "paper" else HerReplayBuffer
        buffer_kwargs = {
            "n_sampled_goal": preset.her_n_sampled_goal,
            "goal_selection_strategy": "future",
        }
    return SAC(
        policy,
        env,
        learning_rate=preset.learning_rate,
        buffer_size=preset.buffer_size,
        learning_starts=preset.learning_starts,
        batch_size=preset.batch_size,
        tau=preset.tau,
        gamma=preset.gamma,
        train_freq=preset.train_freq,
        gradient_steps=preset.gradient_steps,
        replay_buffer_class=buffer_class,
        replay_buffer_kwargs=buffer_kwargs or None,
        ent_coef=preset.ent_coef,
        target_entropy=preset.target_entropy,
        policy_kwargs={
            "net_arch": {"pi": list(preset.actor_net), "qf": list(preset.critic_net)},
            "features_extractor_class": GoalDeviationExtractor,
            "optimizer_kwargs": {"weight_decay": preset.weight_decay},
        },
        tensorboard_log=str(tensorboard) if tensorboard else None,
        seed=seed,
        device="cpu",
        verbose=0,
    )


def validation_episodes(n: int) -> list[int]:
    return [VALIDATION_SEED + k for k in range(n)]


def evaluate_model(model: SAC, seeds: list[int], observe_devices: bool) -> dict[str, float]:
    """Deterministic episodes of the paper-heatup distribution at the given seeds."""

    def controller(obs: dict[str, np.ndarray]) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return action

    return summarize(run_episodes(controller, seeds, observe_devices=observe_devices))


class TrainMonitor(BaseCallback):
    """Progress bar, per-episode reward terms, validation, checkpoints."""

    model: SAC

    def __init__(
        self,
        run: RunDir,
        preset: TrainPreset,
        total: int,
        state: dict[str, Any],
        show_progress: bool,
        checkpoint_every_s: float = CHECKPOINT_EVERY_S,
    ) -> None:
        super().__init__()
        self.checkpoint_every_s = checkpoint_every_s
        self.last_checkpoint = time.perf_counter()
        self.stop_requested = False
        """Set by the first Ctrl-C: stop at the next step."""
        self.run = run
        self.preset = preset
        self.total = total
        self.state = state
        self.show_progress = show_progress
        self.recent: deque[bool] = deque(maxlen=100)
        self.started = time.perf_counter()
        self.wall_before = float(state["wall_s"])  # wall time of earlier sessions (resume)
        self.next_eval = state.get("next_eval", preset.eval_every_steps)

    def elapsed(self) -> float:
        """Wall-clock seconds of training so far, over all sessions of the run."""
        return self.wall_before + time.perf_counter() - self.started

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self.terms = np.zeros((n, len(mdp.REWARD_TERMS)))
        self.lengths = np.zeros(n, dtype=np.int64)
        new = not self.run.progress.exists()
        self.progress_fh = self.run.progress.open("a", newline="")
        self.progress = csv.writer(self.progress_fh)
        if new:
            self.progress.writerow(PROGRESS_COLUMNS)
        self.bar = tqdm(
            total=self.total,
            initial=self.num_timesteps,
            unit="step",
            disable=not self.show_progress,
            dynamic_ncols=True,
            desc=f"train {self.preset.name}",
        )

    def _on_step(self) -> bool:
        if self.stop_requested:  # Ctrl-C: leave learn() now (see _graceful_sigint)
            return False
        infos = self.locals["infos"]
        dones = self.locals["dones"]
        wall = self.elapsed()
        for i, info in enumerate(infos):
            self.terms[i] += [info["reward_terms"][t] for t in mdp.REWARD_TERMS]
            self.lengths[i] += 1
            if dones[i]:
                self.state["episodes"] += 1
                self.recent.append(bool(info["is_success"]))
                self.progress.writerow(
                    [
                        self.state["episodes"],
                        self.num_timesteps,
                        f"{wall:.1f}",
                        i,
                        self.lengths[i],
                        f"{self.terms[i].sum():.2f}",
                        *(f"{x:.2f}" for x in self.terms[i]),
                        int(info["is_success"]),
                        info["violation"] or "",
                    ]
                )
                self.terms[i] = 0.0
                self.lengths[i] = 0
        self.bar.update(len(infos))
        if self.recent:
            self.bar.set_postfix(
                episodes=self.state["episodes"],
                success=f"{np.mean(self.recent):.0%}",
                val=f"{self.state.get('best_success', 0.0):.0%}",
            )
        if self.num_timesteps >= self.next_eval:
            self.next_eval += self.preset.eval_every_steps
            self.validate(wall)
        elif time.perf_counter() - self.last_checkpoint >= self.checkpoint_every_s:
            self.checkpoint(wall, save_buffer=True)  # a kill loses minutes, not 40,000 steps
        return True

    def validate(self, wall: float) -> None:
        result = evaluate_model(
            self.model, validation_episodes(self.preset.eval_episodes), self.preset.observe_devices
        )
        new = not self.run.validation.exists()
        with self.run.validation.open("a", newline="") as fh:
            writer = csv.writer(fh)
            if new:
                writer.writerow(["timesteps", "wall_s", *result])
            writer.writerow([self.num_timesteps, f"{wall:.1f}", *result.values()])
        score = (result["success_rate"], -result["violation_rate"], result["mean_return"])
        best = tuple(self.state.get("best_score", (-math.inf,) * 3))
        if score > best:
            self.state["best_score"] = list(score)
            self.state["best_success"] = result["success_rate"]
            self.state["best_timesteps"] = self.num_timesteps
            checkpoints.save_model(self.model, self.run.best)
        if "first_90_wall_s" not in self.state and result["success_rate"] >= 0.9:
            self.state["first_90_wall_s"] = wall
            self.state["first_90_timesteps"] = self.num_timesteps
        self.checkpoint(wall, save_buffer=False)

    def checkpoint(self, wall: float, save_buffer: bool) -> None:
        checkpoints.save_model(self.model, self.run.last)
        if save_buffer and self.model.replay_buffer is not None:
            checkpoints.save_buffer(self.model.replay_buffer, self.run.buffer)  # type: ignore[arg-type]
        self.last_checkpoint = time.perf_counter()
        self.state.update(
            timesteps=self.num_timesteps,
            wall_s=wall,
            next_eval=self.next_eval,
            buffer_saved=save_buffer
            or (self.state.get("buffer_saved", False) and self.run.buffer.exists()),
        )
        self.progress_fh.flush()
        _atomic_write(self.run.state, json.dumps(self.state, indent=2))

    def close(self) -> None:
        self.bar.close()
        self.progress_fh.close()


def _config_toml(preset: TrainPreset, seed: int, command: list[str]) -> str:
    lines = [
        "# written by npprl train; rerun the command below to repeat this run",
        f"command = {json.dumps(' '.join(command))}",
        f"seed = {seed}",
        f"npprl = {json.dumps(npprl.__version__)}",
        f"stable_baselines3 = {json.dumps(stable_baselines3.__version__)}",
        f"torch = {json.dumps(th.__version__)}",
        f"python = {json.dumps(platform.python_version())}",
        f"machine = {json.dumps(platform.machine() + ', ' + str(os.cpu_count()) + ' cores')}",
        "",
        "[preset]",
    ]
    for key, value in preset.to_dict().items():
        lines.append(f"{key} = {json.dumps(value)}")
    return "\n".join(lines) + "\n"


def train(
    preset: TrainPreset,
    seed: int,
    out: Path,
    resume: bool = False,
    show_progress: bool = True,
    test_episodes: int = 100,
    command: list[str] | None = None,
    checkpoint_every_s: float = CHECKPOINT_EVERY_S,
) -> dict[str, Any]:
    """Train, validate periodically, checkpoint (at each validation and every
    ``checkpoint_every_s`` of wall time); end with a test on unseen seeds and the exported
    actor. Ctrl-C saves the last checkpoint (and replay buffer) and returns."""
    if test_episodes < 1:
        raise ValueError(f"test_episodes = {test_episodes}: need at least 1")
    if not checkpoint_every_s > 0:
        raise ValueError(f"checkpoint_every_s = {checkpoint_every_s}: must be > 0")
    run = RunDir(Path(out))
    if run.root.exists() and any(run.root.iterdir()) and not resume:
        raise FileExistsError(
            f"run folder {run.root} is not empty: pass --resume to continue "
            "it, or choose another --out"
        )
    if resume:
        checkpoints.refuse_pickles(run.checkpoints)
        if not run.last.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {run.last}")
    run.checkpoints.mkdir(parents=True, exist_ok=True)
    env = HeatupVecEnv(num_envs=preset.n_envs, observe_devices=preset.observe_devices)
    env.seed(seed)
    state: dict[str, Any] = {"episodes": 0, "wall_s": 0.0}
    if resume:
        saved = TrainPreset.from_toml(run.root / "config.toml")
        if saved.replace(total_timesteps=preset.total_timesteps) != preset:
            raise ValueError(
                f"--resume: {run.root} was trained with a different preset "
                f"({saved.name}); rerun with the same options (only "
                "--timesteps may change)"
            )
        try:
            state = json.loads(run.state.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"--resume: {run.state} unreadable ({exc})") from None
        if not isinstance(state, dict) or not {"episodes", "wall_s"} <= set(state):
            raise ValueError(f"--resume: {run.state} is not an npprl training state")
        model = build_model(preset, env, seed, run.root / "tensorboard")
        checkpoints.load_model(model, run.last)
        if state.get("buffer_saved") and run.buffer.exists():
            checkpoints.load_buffer(model.replay_buffer, run.buffer)  # type: ignore[arg-type]
    else:
        _atomic_write(run.root / "config.toml", _config_toml(preset, seed, command or sys.argv))
        model = build_model(preset, env, seed, run.root / "tensorboard")
    monitor = TrainMonitor(
        run, preset, preset.total_timesteps, state, show_progress, checkpoint_every_s
    )
    remaining = preset.total_timesteps - model.num_timesteps
    interrupted = False
    previous = _graceful_sigint(monitor)
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=monitor,
                reset_num_timesteps=not resume,
                tb_log_name="sac",
                log_interval=10,
            )
        interrupted = monitor.stop_requested
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        if hasattr(monitor, "bar"):
            monitor.checkpoint(monitor.elapsed(), save_buffer=True)
            monitor.close()
    result: dict[str, Any] = {
        "interrupted": interrupted,
        "timesteps": model.num_timesteps,
        "state": state,
    }
    if interrupted:
        return result
    if run.best.exists():  # the best validated policy becomes the run's result
        checkpoints.load_policy(model, run.best)
    final = model
    _atomic_save_model(final, run.root / "model.zip")
    card = {
        "preset": preset.name,
        "seed": seed,
        "timesteps": state.get("best_timesteps", model.num_timesteps),
        "observe_devices": preset.observe_devices,
        "command": " ".join(command or sys.argv),
        "train_wall_s": state["wall_s"],
    }
    actor = ActorPolicy.from_sb3(final, card)
    actor.save(run.root / "actor")
    seeds = [TEST_SEED + k for k in range(test_episodes)]
    test = summarize(
        run_episodes(lambda o: actor.predict(o)[0], seeds, observe_devices=preset.observe_devices)
    )
    result.update(
        test=test,
        test_seeds=[seeds[0], seeds[-1]],
        actor=card,
        first_90_wall_s=state.get("first_90_wall_s"),
        best_validation_success=state.get("best_success"),
    )
    _atomic_write(run.root / "eval.json", json.dumps(result, indent=2) + "\n")
    return result
