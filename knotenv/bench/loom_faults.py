"""Colour fidelity of the pile preparation alone under injected faults (no knot env): many seeds, fast.

``python -m knotenv.bench.loom_faults --pattern star --rows 4 --knots 8 --seeds 10 --set faults.geneva_slip=0.1``

Every knot of the pattern is prepared by :class:`~knotenv.loom.mechanisms.LoomMechanisms` (the simulated
box, Geneva and knife); a knot counts when the presented pile has the target colour. This isolates the
mechanism faults from the knot env's own failures; the full loop is ``python -m knotenv.cli.weave``.
Prints the share with its 95 % Wilson interval and the counts per outcome
(JSON with ``--json``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from knotenv.atomic import atomic_write
from knotenv.config import parse_kv
from knotenv.eval.stats import wilson_interval
from knotenv.loom.config import make_loom_config
from knotenv.loom.mechanisms import LoomMechanisms, MechanismFault
from knotenv.loom.patterns import load_pattern


def run(pattern: str, rows: int, knots: int, seeds: int, overrides: dict, pitch: float = 2.5e-3) -> dict:
    lc = make_loom_config(overrides or None)
    pat = load_pattern(pattern, rows, knots, fit=lc.pattern.fit)
    m = LoomMechanisms(lc, pat.knots, pitch, 15.0, lc.pattern.palette_size)
    out = {"right": 0, "no_pile": 0, "wrong_colour": 0, "halted": 0}
    n = 0
    for seed in range(seeds):
        m.reset(np.random.default_rng(seed))
        for c in pat.grid.ravel():
            n += 1
            try:
                got = m.prepare_pile(int(c))[1]
            except MechanismFault:
                out["halted"] += 1
                break
            key = "right" if got == c else ("no_pile" if got < 0 else "wrong_colour")
            out[key] += 1
    lo, hi = wilson_interval(out["right"], n)
    return {"knots": n, **out, "colour_fidelity": out["right"] / n, "ci95": [lo, hi], "overrides": overrides}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m knotenv.bench.loom_faults", description=__doc__.split("\n\n")[0])
    p.add_argument("--pattern", default="star")
    p.add_argument("--rows", type=int, default=4)
    p.add_argument("--knots", type=int, default=8)
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    r = run(a.pattern, a.rows, a.knots, a.seeds, parse_kv(a.set))
    print(
        f"colour fidelity {100 * r['colour_fidelity']:.1f} % ({r['right']}/{r['knots']}, 95 % CI "
        f"{100 * r['ci95'][0]:.1f}–{100 * r['ci95'][1]:.1f} %); no pile {r['no_pile']}, wrong colour "
        f"{r['wrong_colour']}, halted {r['halted']}"
    )
    if a.json:
        atomic_write(a.json, lambda tmp: Path(tmp).write_text(json.dumps(r, indent=2)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
