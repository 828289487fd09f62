"""The run folder: atomic writes, the resolved config, checkpoints and resume.

Layout of a run folder::

    config.yaml          every field (train sections, env overrides, resolved env per fidelity)
    run.json             command line, versions, start/end time, measured throughput
    checkpoints/         model_<N>_steps.zip + model_<N>_steps_vecnormalize.pkl + policy_meta.json
    eval/evaluations.npz the EvalCallback's record (timesteps, results, successes)
    tb/                  TensorBoard logs
    model.zip, vecnormalize.pkl, policy_meta.json, eval.json, learning_curve.png

Everything is written to a temporary file in the same folder and moved into
place with ``os.replace``, so an interrupted run never leaves a half file.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from knotenv.atomic import atomic_write as _atomic_write

CHECKPOINTS = "checkpoints"
PREFIX = "model"
_CKPT = re.compile(rf"^{PREFIX}_(\d+)_steps\.zip$")


def atomic_write(path: str | Path, write: Callable[[str], None], suffix: str = "") -> Path:
    """Call ``write(tmp_path)`` and move the result to ``path`` atomically (see :mod:`knotenv.atomic`).

    ``suffix`` is appended to the temporary name for writers that insist on an
    extension (SB3's ``save`` adds ``.zip`` when it is missing).
    """
    return _atomic_write(path, write, suffix=suffix)


def write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def write_json(path: str | Path, data: Any) -> Path:
    return write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def read_json(path: str | Path) -> Any:
    """The JSON in ``path``, or None when there is no such file."""
    p = Path(path)
    return json.loads(p.read_text()) if p.is_file() else None


def _json_default(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON serializable")


def write_yaml(path: str | Path, data: dict, header: str = "") -> Path:
    return write_text(path, header + yaml.safe_dump(data, sort_keys=False))


def save_model(model, path: str | Path) -> Path:
    """``model.save`` to ``path`` (a ``.zip``), atomically."""
    return atomic_write(path, model.save, suffix=".zip")


def save_vecnormalize(venv, path: str | Path) -> Path:
    return atomic_write(path, venv.save)


def checkpoint_paths(run_dir: str | Path, steps: int) -> tuple[Path, Path]:
    d = Path(run_dir) / CHECKPOINTS
    # "<stem>_vecnormalize.pkl": the sidecar name policies.loading.load_policy looks for
    return d / f"{PREFIX}_{steps}_steps.zip", d / f"{PREFIX}_{steps}_steps_vecnormalize.pkl"


def latest_checkpoint(run_dir: str | Path) -> tuple[int, Path, Path | None] | None:
    """``(steps, model.zip, vecnormalize.pkl or None)`` of the newest checkpoint, or None."""
    d = Path(run_dir) / CHECKPOINTS
    if not d.is_dir():
        return None
    found = [(int(m.group(1)), p) for p in d.iterdir() if (m := _CKPT.match(p.name))]
    if not found:
        return None
    steps, model = max(found)
    vn = checkpoint_paths(run_dir, steps)[1]
    return steps, model, vn if vn.is_file() else None


def default_run_dir(config_path: str | Path | None, root: str | Path = "runs") -> Path:
    name = Path(config_path).stem if config_path else "run"
    return Path(root) / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


__all__ = [
    "atomic_write",
    "checkpoint_paths",
    "default_run_dir",
    "latest_checkpoint",
    "save_model",
    "save_vecnormalize",
    "write_json",
    "write_text",
    "write_yaml",
]
