"""A training run folder as a docs/results record: what was trained, how long it took, what the harness found.

    python -c "from knotenv.training.results import write_record; write_record('runs/X', 'docs/results/Y.json')"

The record holds the command, the resolved config's training sections, the clone's demos (``bc/bc.json``), the
kept policy (``best/best.json``), each training segment's wall time and throughput, the final evaluation per
policy (success with its Wilson interval and episode count, knot time, failure reasons; no per-episode rows)
and the machine with its commit.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from knotenv.atomic import write_json_atomic
from knotenv.machine import machine_info

FIGURES = ("episodes", "successes", "success_rate", "ci95", "knot_time_mean", "knot_time_p90", "failure_reasons")


def _json(path: Path):
    return json.loads(path.read_text()) if path.is_file() else None


def record(run: str | Path) -> dict:
    run = Path(run)
    info = _json(run / "run.json") or {}
    ev = _json(run / "eval.json") or {}
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    fit = _json(run / "bc" / "bc.json")
    names = {str(run / "model.zip"): "fine-tuned (model.zip)", str(run / "bc" / "model.zip"): "clone (bc/model.zip)"}
    policies = {
        names.get(spec, spec): {f: fig.get(f) for f in FIGURES} for spec, fig in (ev.get("policies") or {}).items()
    }
    return {
        "command": info.get("command"),
        "eval_command": ev.get("command"),
        "eval": {k: ev.get(k) for k in ("env", "randomize", "fidelity", "episodes", "seed")},
        "policies": policies,
        "kept": _json(run / "best" / "best.json"),
        "demos": None if fit is None else fit["demos"],
        "bc_fit": None if fit is None else {k: v for k, v in fit["fit"].items() if k != "losses"},
        "segments": info.get("segments"),
        "final_eval_wall_s": info.get("final_eval_wall_s"),
        "started": (info.get("segments") or [{}])[0].get("started"),
        "finished": info.get("finished"),
        "config": {k: v for k, v in cfg.items() if k != "env_resolved"},
        "machine": machine_info(),
    }


def write_record(run: str | Path, out: str | Path) -> Path:
    return write_json_atomic(out, record(run), default=float)


__all__ = ["record", "write_record"]
