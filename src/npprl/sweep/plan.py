"""What a sweep runs: its variants (a grid over preset fields), its seeds, and one trial per
(variant, seed), each an ordinary ``npprl train`` run folder. Pure data: no Ray here, so a
sweep's plan can be built, checked and saved before anything starts.

A sweep folder holds::

    sweep.json          the plan (preset, variants, seeds, trials), written first
    runs/TRIAL/         each trial's run folder, as ``npprl train --out`` writes it
    trials/TRIAL.json   each trial's attempts (process, node, how it ended)
    tune/               Ray Tune's experiment state (what ``--resume`` restores)
    report.md, report.html, figures/   ``npprl sweep-report``
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from npprl.agents.presets import TrainPreset
from npprl.agents.presets import get as get_preset
from npprl.agents.run_folder import RunFolder
from npprl.files import read_json_object, write_text_atomically

PLAN_VERSION = 2
"""2 (npprl 0.5): sweep.json holds the whole base preset. Version 1 held only its name, and a
name means what the preset says now: a plan must not change with the code."""
MAX_TRIALS = 1000

V1_PRESETS: dict[str, TrainPreset] = {
    "fast": get_preset("fast").replace(
        her="future", task="whole", smooth_temporal=0.0, smooth_spatial=0.0
    ),
    "paper": get_preset("paper"),
}
"""What a version-1 plan's preset name meant: the presets while version 1 was written (npprl
0.4; ``fast`` became HER paper on the wide task in 0.5, and smooth in 0.6)."""


@dataclass(frozen=True)
class Trial:
    name: str
    """Folder name: ``VARIANT-seedN``."""
    variant: str
    seed: int
    changes: dict[str, Any]
    """Preset fields this variant changes."""


@dataclass(frozen=True)
class SweepPlan:
    preset: str
    seeds: tuple[int, ...]
    variants: dict[str, dict[str, Any]]
    """Variant name -> the preset fields it changes (``base`` for none)."""
    test_episodes: int
    cpus_per_trial: int
    base: TrainPreset | None = None
    """The preset the variants change, whole; default: the named preset as it is now."""

    def __post_init__(self) -> None:
        if self.base is None:
            object.__setattr__(self, "base", get_preset(self.preset))

    @property
    def base_preset(self) -> TrainPreset:
        assert self.base is not None  # set in __post_init__
        return self.base

    @property
    def trials(self) -> list[Trial]:
        return [
            Trial(f"{name}-seed{seed}", name, seed, changes)
            for name, changes in self.variants.items()
            for seed in self.seeds
        ]

    def preset_for(self, trial: Trial) -> TrainPreset:
        return self.variant_preset(trial.variant)

    def variant_preset(self, name: str) -> TrainPreset:
        return self.base_preset.replace(**self.variants[name])

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": PLAN_VERSION,
            "preset": self.preset,
            "seeds": list(self.seeds),
            "variants": {k: jsonable(v) for k, v in self.variants.items()},
            "test_episodes": self.test_episodes,
            "cpus_per_trial": self.cpus_per_trial,
            "base": self.base_preset.to_dict(),
            "trials": [
                {"name": t.name, "variant": t.variant, "seed": t.seed, "run": f"runs/{t.name}"}
                for t in self.trials
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SweepPlan:
        version = data.get("version")
        preset = str(data["preset"])
        if version == PLAN_VERSION:
            base = TrainPreset.from_dict(data["base"])
        elif version == 1:
            if preset not in V1_PRESETS:
                known = ", ".join(V1_PRESETS)
                raise ValueError(
                    f"sweep.json version 1, preset {preset!r}: its presets were {known}"
                )
            base = V1_PRESETS[preset]
        else:
            raise ValueError(f"sweep.json version {version!r}: need {PLAN_VERSION} (or 1)")
        variants = {name: from_json(ch) for name, ch in data["variants"].items()}
        plan = cls(
            preset,
            tuple(int(s) for s in data["seeds"]),
            variants,
            int(data["test_episodes"]),
            int(data["cpus_per_trial"]),
            base,
        )
        plan.check()
        return plan

    def check(self) -> None:
        """Every variant's preset is valid (the preset's own checks name the value)."""
        if not self.seeds:
            raise ValueError("no seeds")
        if len(self.trials) > MAX_TRIALS:
            raise ValueError(f"{len(self.trials)} trials: at most {MAX_TRIALS}")
        for name, changes in self.variants.items():
            try:
                self.base_preset.replace(**changes)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"variant {name}: {exc}") from None


def jsonable(changes: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in changes.items()}


def from_json(changes: dict[str, Any]) -> dict[str, Any]:
    """``jsonable`` undone: preset fields typed as tuples back to tuples (KeyError for a
    field the preset does not have)."""
    hints = get_type_hints(TrainPreset)
    return {k: tuple(v) if get_origin(hints[k]) is tuple else v for k, v in changes.items()}


# ------------------------------------------------------------------------ parsing flags
def parse_seeds(text: str) -> tuple[int, ...]:
    """``0-9``, ``0,3,5`` or a mix (``0-2,7``) -> the seeds, in order, without repeats."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not match:
            raise ValueError(f"--seeds {text!r}: need seeds like 0-9 or 0,3,5 (integers >= 0)")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) else first
        if last < first:
            raise ValueError(f"--seeds {part!r}: the range ends before it starts")
        seeds += range(first, last + 1)
    unique = tuple(dict.fromkeys(seeds))
    if len(unique) > MAX_TRIALS:
        raise ValueError(f"--seeds {text!r}: {len(unique)} seeds, at most {MAX_TRIALS}")
    return unique


def parse_value(field: str, text: str) -> Any:
    """One grid value of preset field ``field`` from its text, typed by the field."""
    hints = get_type_hints(TrainPreset)
    if field not in hints or field == "name":
        known = ", ".join(f.name for f in fields(TrainPreset) if f.name != "name")
        raise ValueError(f"--grid {field}: not a preset field; known: {known}")
    kind = hints[field]
    try:
        if get_origin(kind) is Literal:
            if text not in get_args(kind):
                raise ValueError
            return text
        if kind is bool:
            if text.lower() not in ("true", "false"):
                raise ValueError
            return text.lower() == "true"
        if get_origin(kind) is tuple:
            return tuple(int(x) for x in text.split("x"))
        if kind is int:
            return int(text)
        if kind is float:
            return float(text)
        return text
    except ValueError:
        need = {
            bool: "true or false",
            int: "an integer",
            float: "a number",
        }.get(kind, "layer sizes like 128x128" if get_origin(kind) is tuple else "")
        if get_origin(kind) is Literal:
            need = "one of " + ", ".join(get_args(kind))
        raise ValueError(f"--grid {field}={text}: need {need or 'text'}") from None


def parse_grid(items: list[str], her: list[str] | None) -> dict[str, list[Any]]:
    """``FIELD=V1,V2`` items (and ``--her future,off``) -> field -> values."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        field, sep, values = item.partition("=")
        field = field.strip().replace("-", "_")
        if not sep or not values:
            raise ValueError(f"--grid {item!r}: need FIELD=V1,V2")
        if field in grid:
            raise ValueError(f"--grid {field}: given twice")
        grid[field] = [parse_value(field, v.strip()) for v in values.split(",")]
    if her:
        if "her" in grid:
            raise ValueError("--her and --grid her=...: give one")
        grid["her"] = [parse_value("her", h) for h in her]
    return grid


def variants_of(grid: dict[str, list[Any]]) -> dict[str, dict[str, Any]]:
    """Every combination of the grid, named by its values (``her-off_learning_rate-0.001``);
    ``base`` for an empty grid."""
    if not grid:
        return {"base": {}}
    out: dict[str, dict[str, Any]] = {}
    for combo in itertools.product(*grid.values()):
        changes = dict(zip(grid, combo, strict=True))
        name = "_".join(f"{k}-{_label(v)}" for k, v in changes.items())
        out[name] = changes
    return out


def _label(value: Any) -> str:
    text = "x".join(map(str, value)) if isinstance(value, tuple) else str(value)
    return re.sub(r"[^A-Za-z0-9.+]", "", text.replace("-", "m"))


# ----------------------------------------------------------------------------- folders
def save_plan(root: Path, plan: SweepPlan, command: list[str]) -> None:
    root.mkdir(parents=True, exist_ok=True)
    text = json.dumps({**plan.to_dict(), "command": " ".join(command)}, indent=1) + "\n"
    write_text_atomically(root / "sweep.json", text)


def load_plan(root: Path) -> SweepPlan:
    data = read_json_object(root / "sweep.json")
    if data is None:
        raise FileNotFoundError(f"{root}: no sweep.json (not a sweep folder of npprl sweep)")
    try:
        return SweepPlan.from_dict(data)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{root / 'sweep.json'}: damaged ({exc})") from None


def finished(root: Path, trial: Trial) -> bool:
    """A trial is finished when its run folder has its result (eval.json)."""
    return RunFolder(root / "runs" / trial.name).finished
