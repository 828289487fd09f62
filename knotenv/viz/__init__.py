"""Episode visualization in Rerun, outside the env: it only reads the simulation.

* :func:`capture_frame` — a snapshot dict of a knot env's state and the step's scalars
* :class:`RerunLogger` — writes snapshots to an ``rr.RecordingStream``
* :class:`EpisodeRecorder` — ``on_reset`` / ``on_step`` / ``close`` hooks; target ``*.rrd``, ``"spawn"`` or ``"serve"``
* :class:`RerunRecord` — gymnasium wrapper recording every step
* :func:`log_carpet` — the loom-cycle carpet grid as an image
* :mod:`knotenv.viz.serve` — the loopback-bound Rerun server and the CLIs' ``--rerun-bind``

See ``docs/how-to/rerun.md`` for the entity paths and timelines. The names below are imported on first
use, so ``knotenv.viz.serve`` (argument parsing) does not load the Rerun SDK.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "default_blueprint": "knotenv.viz.blueprint",
    "carpet_image": "knotenv.viz.carpet",
    "log_carpet": "knotenv.viz.carpet",
    "knot_class_code": "knotenv.viz.frames",
    "capture_frame": "knotenv.viz.frames",
    "mechanism_geometry": "knotenv.viz.frames",
    "EpisodeRecorder": "knotenv.viz.recorder",
    "open_stream": "knotenv.viz.recorder",
    "RerunLogger": "knotenv.viz.rerun_logger",
    "tension_color": "knotenv.viz.rerun_logger",
    "RerunRecord": "knotenv.viz.wrapper",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'knotenv.viz' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
