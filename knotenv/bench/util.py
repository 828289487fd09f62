"""Small helpers for :mod:`knotenv.bench`: statistics, load, the command line, atomic JSON."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

from knotenv.atomic import write_json_atomic as _write_json_atomic


def summary(values) -> dict:
    """``{"median", "min", "max", "runs"}`` of a list of numbers (one per run)."""
    v = [float(x) for x in values]
    if not v:
        raise ValueError("summary() needs at least one value")
    return {"median": float(np.median(v)), "min": min(v), "max": max(v), "runs": len(v)}


def loglog_slope(counts, times) -> float | None:
    """Least-squares slope of log(time) against log(count); None with fewer than two points."""
    c, t = np.asarray(counts, float), np.asarray(times, float)
    if len(c) < 2 or len(set(c.tolist())) < 2:
        return None
    return float(np.polyfit(np.log(c), np.log(t), 1)[0])


def loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def command_line(argv: list[str] | None = None) -> str:
    """The command as typed; ``argv`` (without the program) when called in-process."""
    args = sys.argv[1:] if argv is None else list(argv)
    return " ".join([sys.executable, "-m", "knotenv.bench", *args])


def _clean(obj):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json_atomic(path: str | Path, data: dict) -> Path:
    """Write ``data`` (non-finite floats as null) as JSON atomically (see :mod:`knotenv.atomic`)."""
    return _write_json_atomic(path, _clean(data))


def save_report(path: str | Path | None, report: dict) -> int:
    """A probe's last step: write ``report`` where ``--json`` says (if it does); the exit status 0."""
    if path:
        write_json_atomic(path, report)
    return 0
