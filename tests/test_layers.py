"""The package's layers import one way: a package only imports those below it."""

from __future__ import annotations

import ast
from pathlib import Path

import npprl

ROOT = Path(npprl.__file__).parent
LAYERS = (
    ("protocol", "files", "plant", "inference"),
    ("registration", "envs"),
    ("agent",),  # the agent's card and act, below its backends (deploy, agents)
    ("baselines", "deploy"),
    ("control",),
    ("agents",),  # trains with the shield in the loop (control.shield_env)
    ("explain",),
    ("evaluation",),
    ("console", "bench", "sweep"),
    ("cli", "npprl"),
)
"""Bottom to top; a package may import those of lower layers (and its own)."""


def _package(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("").parts
    return "npprl" if rel == ("__init__",) else rel[0]


def imports() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for path in ROOT.rglob("*.py"):
        here = _package(path)
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] == "npprl" and len(parts) > 1 and parts[1] != here:
                    out.setdefault(here, set()).add(parts[1])
    return out


def test_packages_import_only_lower_layers() -> None:
    rank = {p: i for i, layer in enumerate(LAYERS) for p in layer}
    found = imports()
    assert set(found) <= set(rank), f"a package with no layer: {set(found) - set(rank)}"
    upward = sorted(f"{a} -> {b}" for a, deps in found.items() for b in deps if rank[b] >= rank[a])
    assert not upward, f"imports against the layers: {upward}"


def test_the_environment_package_does_not_need_stable_baselines3() -> None:
    """npprl.envs is a Gymnasium environment; the SB3 adapter lives in npprl.agents."""
    found = []
    for path in (ROOT / "envs").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            found += [f"{path.name}: {n}" for n in names if n.split(".")[0] == "stable_baselines3"]
    assert not found
