"""The agent shipped inside the package (actor weights only, loaded with weights_only)."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

from npprl.agents.actor import ActorPolicy
from npprl.agents.run_folder import is_actor_folder

PRETRAINED = "fast"


def pretrained_dir(name: str = PRETRAINED) -> Path:
    path = Path(str(resources.files("npprl.agents") / "pretrained" / name))
    if not is_actor_folder(path):
        raise FileNotFoundError(f"no pretrained agent {name!r} in the package ({path})")
    return path


def load_pretrained(name: str = PRETRAINED) -> ActorPolicy:
    """The shipped agent: ``predict(obs, deterministic=True)`` on single or batched obs."""
    return ActorPolicy.load(pretrained_dir(name))


def pretrained_card(name: str = PRETRAINED) -> dict[str, Any]:
    """How the shipped agent was trained and how it evaluated."""
    card: dict[str, Any] = json.loads((pretrained_dir(name) / "card.json").read_text())
    return card
