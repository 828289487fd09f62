"""PPO from scratch on the task ladder's rungs: the configs, and their results as a docs/results record.

A rung is a registered env that ends at one ladder stage (``knotenv/SymmetricKnot-WrapFirst-v0``: the first warp
wrapped; :mod:`knotenv.knots.stages`), trained with ``train.py`` like any knot env::

    nice -n 10 python train.py --config configs/ppo_ladder_wrap_first.yaml --run-dir runs/ladder_wrap_first

The trainer's final evaluation (the harness, standard reset, held-out seeds, the scripted knot beside it on the
same rung) is the rung's figure. :func:`results_record` turns such a run folder into the record stored in
``docs/results/ppo_ladder_<rung>.json``: the success rate with its Wilson interval and episode count, the periodic
evaluations as the learning curve, the resolved config, the commit and the machine.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from knotenv import ladder_env_id
from knotenv.atomic import write_json_atomic
from knotenv.machine import machine_info

RUNGS = ("wrap_first", "wrap_second")  # the rungs with a PPO-from-scratch target (issue 41: >= 80 % each)
CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"


def config_path(rung: str, knot: str = "symmetric") -> Path:
    """The training config of a rung (``configs/ppo_ladder_<rung>.yaml``; the symmetric knot's ladder)."""
    ladder_env_id(knot, rung)  # ValueError naming the knot's stages
    if knot != "symmetric":
        raise ValueError(f"the ladder configs are for the symmetric knot; {knot!r} has none yet")
    path = CONFIG_DIR / f"ppo_ladder_{rung}.yaml"
    if not path.is_file():
        raise ValueError(f"rung {rung!r} has no training config ({path.name}); rungs with one: {list(RUNGS)}")
    return path


def learning_curve(run: str | Path) -> list[dict]:
    """The periodic evaluations of a run (``eval/evaluations.npz``): steps, success rate, episodes, mean return."""
    npz = Path(run) / "eval" / "evaluations.npz"
    if not npz.is_file():
        return []
    with np.load(npz) as d:
        succ = d["successes"] if "successes" in d else None
        return [
            {
                "timesteps": int(t),
                "success_rate": None if succ is None else float(np.mean(succ[i])),
                "episodes": int(d["results"].shape[1]),
                "return_mean": float(np.mean(d["results"][i])),
            }
            for i, t in enumerate(d["timesteps"])
        ]


def results_record(run: str | Path, rung: str) -> dict:
    """The docs/results record of a trained rung's run folder (see the module doc)."""
    run = Path(run)
    ev = json.loads((run / "eval.json").read_text())
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    info = json.loads((run / "run.json").read_text()) if (run / "run.json").is_file() else {}
    model = str(run / "model.zip")
    figures = {
        k: {f: v[f] for f in ("success_rate", "ci95", "episodes", "successes")} for k, v in ev["policies"].items()
    }
    return {
        "kind": "ppo_ladder_rung",
        "rung": rung,
        "env_id": cfg["train"]["env_id"],
        "reward_mode": cfg["env"].get("task", {}).get("reward_mode", "dense"),
        "policy": figures.get(model) or next(iter(figures.values())),
        "baseline": {k: v for k, v in figures.items() if k != model},
        "num_timesteps": info.get("num_timesteps"),
        "train_wall_s": sum(s.get("wall_s") or 0 for s in info.get("segments", [])) or None,
        "learning_curve": learning_curve(run),
        "eval_command": ev.get("command"),
        "train_command": info.get("command"),
        "segments": [
            {k: seg.get(k) for k in ("command", "started_at_steps", "num_timesteps", "wall_s")}
            for seg in info.get("segments", [])
        ],
        "config": {k: v for k, v in cfg.items() if k != "env_resolved"},
        "machine": machine_info(),
    }


def write_results(run: str | Path, rung: str, out: str | Path) -> Path:
    """Write :func:`results_record` to ``out`` (JSON, atomically)."""
    return write_json_atomic(out, results_record(run, rung))


__all__ = ["CONFIG_DIR", "RUNGS", "config_path", "learning_curve", "results_record", "write_results"]
