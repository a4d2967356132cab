"""Files written so that a reader (or a run interrupted half-way) never sees half of one."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any


def replace_atomically(
    path: Path, write: Callable[[Path], object], tmp: Path | None = None
) -> None:
    """``write`` a temporary file next to ``path`` (default ``path`` + ".tmp"), then rename
    it onto ``path`` in one step: ``path`` holds the old content or the new, never a part."""
    tmp = tmp or path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def write_text_atomically(path: Path, text: str) -> None:
    """``path.write_text(text)``, atomically (see ``replace_atomically``)."""
    replace_atomically(path, lambda p: p.write_text(text))


def existing_parent(path: Path) -> Path:
    """``path`` itself if it exists, else its nearest existing ancestor (absolute)."""
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def unwritable_file(path: Path) -> str | None:
    """Why ``path`` could not be written as a file later (None if it could): checked before
    any work, so that an output path with a typo does not lose a long measurement."""
    if path.is_dir():
        return "is a folder, give a file name"
    parent = existing_parent(path.parent)
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot write in {parent}"
    if path.exists() and not os.access(path, os.W_OK):
        return "not writable"
    return None


def read_json_object(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``; None if there is no such file. ValueError naming the
    file if it is not a JSON object (a script that would rewrite it stops, and the file
    stays as it is)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not JSON ({exc}); move it aside or fix it") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a JSON {type(data).__name__}, not an object")
    return data
