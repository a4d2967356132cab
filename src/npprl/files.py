"""Files written so that a reader (or a run interrupted half-way) never sees half of one."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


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
