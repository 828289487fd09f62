"""What a solver option costs per ``mj_step``: ``python -m knotenv.bench.solver_options --fidelity standard``.

Plays one scripted symmetric episode (level 1, seed 10000) and copies the simulation state at four steps of
it (reach, wrap, tails out, tighten). From each state it times bare ``mj_step`` calls in thread CPU time,
once with the model's own options and once per variant, each variant an ``MjOption`` field set on the
same compiled model (``noslip_iterations=0``, ``jacobian=dense`` ...). It measures cost only: a variant's
trajectory differs from the default's, so whether the knot still ties is the harness's question
(``docs/explanation/speed-levers.md``).
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.bench.episode import scripted_states
from knotenv.bench.util import save_report
from knotenv.config import FIDELITIES

STATE_STEPS = (60, 110, 150, 180)  # env steps of the scripted episode whose states are timed from
VARIANTS = (
    {"noslip_iterations": 0},
    {"noslip_iterations": 1},
    {"jacobian": "dense"},
    {"ls_iterations": 5},
    {"iterations": 10},
)


def _value(key: str, value):
    if key == "jacobian":
        return getattr(mujoco.mjtJacobian, f"mjJAC_{str(value).upper()}")
    return value


def mid_knot_states(fidelity: str, seed: int = 10000, level: int = 1):
    """The env's model and copies of its data after the env steps of index :data:`STATE_STEPS` of a scripted
    episode."""
    states = []
    for _, sim in scripted_states(fidelity, seed, level, tuple(s + 1 for s in STATE_STEPS)):
        d = mujoco.MjData(sim.model)
        mujoco.mj_copyData(d, sim.model, sim.data)
        states.append(d)
    return sim.model, states


def steps_per_cpu_s(model, states, steps: int, options: dict | None = None) -> float:
    """Bare ``mj_step`` calls per thread CPU second from each state, with ``options`` set on ``model.opt``."""
    options = options or {}
    saved = {k: getattr(model.opt, k) for k in options}
    try:
        for k, v in options.items():
            setattr(model.opt, k, _value(k, v))
        cpu = 0.0
        for s in states:
            d = mujoco.MjData(model)
            mujoco.mj_copyData(d, model, s)
            t0 = time.thread_time()
            for _ in range(steps):
                mujoco.mj_step(model, d)
            cpu += time.thread_time() - t0
        return steps * len(states) / cpu
    finally:
        for k, v in saved.items():
            setattr(model.opt, k, v)


def probe(fidelity: str, steps: int = 300, variants=VARIANTS) -> dict:
    model, states = mid_knot_states(fidelity)
    base = steps_per_cpu_s(model, states, steps)
    rows = []
    for v in variants:
        rate = steps_per_cpu_s(model, states, steps, v)
        rows.append({"options": dict(v), "steps_per_cpu_s": rate, "ratio": rate / base})
    again = steps_per_cpu_s(model, states, steps)
    return {
        "fidelity": fidelity,
        "nv": model.nv,
        "steps_per_state": steps,
        "default": base,
        "default_again": again,
        "variants": rows,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m knotenv.bench.solver_options", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fidelity", choices=FIDELITIES, default="standard")
    ap.add_argument("--steps", type=int, default=300, help="mj_step calls timed from each state")
    ap.add_argument("--json", default=None, metavar="OUT.json")
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error(f"--steps={args.steps} must be >= 1")
    r = probe(args.fidelity, args.steps)
    print(
        f"{args.fidelity} (nv {r['nv']}): default {r['default']:.0f} steps per CPU s (again {r['default_again']:.0f})"
    )
    for row in r["variants"]:
        print(f"  {json.dumps(row['options']):32s} {row['steps_per_cpu_s']:8.0f}  x{row['ratio']:.2f}")
    return save_report(args.json, r)


if __name__ == "__main__":
    raise SystemExit(main())
