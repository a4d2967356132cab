"""The run folder's layout lives in one module, which reads actors and clears runs."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import npprl
from npprl.agents import load_pretrained
from npprl.agents.run_folder import (
    CONFIG_HEADER,
    RunFolder,
    actor_folder,
    clear,
    foreign_entries,
    load_actor,
)
from npprl.envs.vector import HeatupVectorEnv

ROOT = Path(npprl.__file__).parent
LAYOUT = ("actor.json", "actor.pt", "eval.json", "checkpoints", "config.toml", "model.zip")


def _literals(path: Path) -> set[str]:
    """The string constants of a module that are not docstrings."""
    tree = ast.parse(path.read_text())
    docs = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    return {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
    }


def test_no_other_module_spells_the_layout() -> None:
    spelled = {
        f"{path.relative_to(ROOT)}: {text!r}"
        for path in ROOT.rglob("*.py")
        if path.name != "run_folder.py"
        for text in _literals(path)
        if not any(c.isspace() for c in text)  # a path, not a message about one
        for name in LAYOUT
        if name in text.split("/") or text.startswith(f"{name}/") or text == name
    }
    assert not spelled, sorted(spelled)


def _run(tmp_path: Path) -> RunFolder:
    run = RunFolder(tmp_path / "run")
    load_pretrained().save(run.actor)
    run.config.write_text(f"{CONFIG_HEADER}; test\n")
    run.checkpoints.mkdir()
    run.last.write_bytes(b"")
    return run


def test_actors_are_found_in_a_run_or_an_actor_folder(tmp_path: Path) -> None:
    run = _run(tmp_path)
    assert actor_folder(run.root) == run.actor == actor_folder(run.actor)
    obs, _ = HeatupVectorEnv(num_envs=2, **load_pretrained().card.env_kwargs).reset(seed=0)
    ours = load_actor(run.root).predict(obs)[0]
    np.testing.assert_array_equal(ours, load_pretrained().predict(obs)[0])
    with pytest.raises(FileNotFoundError, match=r"no actor\.json and actor\.pt"):
        actor_folder(tmp_path)


def test_clear_removes_only_what_npprl_wrote(tmp_path: Path) -> None:
    run = _run(tmp_path)
    (run.actor / "values.json").write_text("{}")  # npprl fit-values writes it: npprl's own
    assert foreign_entries(run.root) == []
    (run.checkpoints / "notes.txt").write_text("mine")
    (run.root / "data.csv").write_text("mine")
    assert foreign_entries(run.root) == ["data.csv", "checkpoints/notes.txt"]
    with pytest.raises(ValueError, match="holds files npprl did not write"):
        clear(run.root)
    assert (run.root / "data.csv").exists()
    (run.checkpoints / "notes.txt").unlink()
    (run.root / "data.csv").unlink()
    clear(run.root)
    assert not run.root.exists()
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.toml").write_text("not ours\n")
    with pytest.raises(ValueError, match="not an npprl run folder"):
        clear(other)
    assert (other / "config.toml").exists()
