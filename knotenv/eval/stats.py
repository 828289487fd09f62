"""Figures that summarize a batch of episodes: success rate with a Wilson interval, times, histograms.

Kept free of simulation code so the arithmetic can be tested on hand-made episode records.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

import numpy as np

Z95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion.

    Unlike the normal approximation it stays inside [0, 1] and is not degenerate
    at 0/n or n/n, which matters for the small episode counts we can afford.
    """
    if n < 1:
        raise ValueError(f"n={n} must be >= 1 for a Wilson interval")
    if not 0 <= successes <= n:
        raise ValueError(f"successes={successes} must lie in [0, n={n}]")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact at the ends (rounding would miss them)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def _mean(xs: Sequence[float]) -> float | None:
    return float(np.mean(xs)) if len(xs) else None


def _hold_tests(episodes: Sequence[dict]) -> dict[str, dict]:
    """Per hold test (bare, woven) that ran: how many knots it judged, how many held, the rate and its interval."""
    out = {}
    for name in sorted({t for e in episodes for t in (e.get("hold_tests") or {})}):
        ran = [e["hold_tests"][name] for e in episodes if name in (e.get("hold_tests") or {})]
        held = sum(h is True for h in ran)
        out[name] = {
            "ran": len(ran),
            "held": held,
            "rate": held / len(ran),
            "ci95": list(wilson_interval(held, len(ran))),
        }
    return out


def summarize(episodes: Sequence[dict]) -> dict:
    """Per-policy figures from :func:`knotenv.cli.evaluate.run_episode` records (docs/reference/results-schema.md)."""
    n = len(episodes)
    if n < 1:
        raise ValueError("summarize needs at least one episode")
    successes = sum(bool(e["success"]) for e in episodes)
    lo, hi = wilson_interval(successes, n)
    knot_times = [float(e["knot_time"]) for e in episodes if e.get("knot_time") is not None]
    # the gap of the knots that formed (a knot class other than none); success needs gap <= task.max_gap
    gaps = [float(e["knot_gap"]) for e in episodes if e.get("knot_gap") is not None and e["knot_class"] != "none"]
    wall = float(sum(e["wall_time"] for e in episodes))
    reasons = Counter(e["failure_reason"] for e in episodes if e.get("failure_reason"))
    classes = Counter(e["knot_class"] for e in episodes)
    return {
        "success_rate": successes / n,
        "ci95": [lo, hi],
        "episodes": n,
        "successes": successes,
        "class_counts": dict(sorted(classes.items())),
        "holds_rate": sum(e.get("holds") is True for e in episodes) / n,
        "hold_tests": _hold_tests(episodes),
        "knot_time_mean": _mean(knot_times),
        "knot_time_p90": float(np.percentile(knot_times, 90)) if knot_times else None,
        "knot_time_measured": len(knot_times),
        "knot_gap_median": float(np.median(gaps)) if gaps else None,
        "knot_gap_measured": len(gaps),
        "wall_time_per_knot": wall / successes if successes else None,
        "wall_time_per_episode": wall / n,
        "sim_time_mean": _mean([float(e["sim_time"]) for e in episodes]),
        "return_mean": _mean([float(e["return"]) for e in episodes]),
        "failure_reasons": dict(reasons.most_common()),
    }
