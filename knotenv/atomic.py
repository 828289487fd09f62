"""Atomic file writes: every report, picture and checkpoint goes to a temporary file first and is
moved into place with ``os.replace``, so an interrupted run never leaves a half-written file."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: str | Path, write: Callable[[str], None], suffix: str | None = None) -> Path:
    """Call ``write(tmp_path)`` and move the result to ``path``.

    ``suffix`` ends the temporary name (default: ``path``'s own suffix) for writers that insist on an
    extension (PIL picks the format from it, SB3's ``save`` appends ``.zip`` when it is missing).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=".tmp" + (path.suffix if suffix is None else suffix), dir=path.parent
    )
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a report or picture is for everyone
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_json_atomic(path: str | Path, data, **dump_kwargs) -> Path:
    """``json.dump(data)`` (indent 2, trailing newline) to ``path`` atomically."""

    def write(tmp: str):
        with open(tmp, "w") as f:
            json.dump(data, f, indent=2, **dump_kwargs)
            f.write("\n")

    return atomic_write(path, write)
