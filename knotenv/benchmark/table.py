"""The benchmark table: one row per baseline, from the per-seed harness figures.

Per row: verified-knot success pooled over its seeds' episodes, with the Wilson interval of that count; the mean
ladder stage reached (:mod:`knotenv.knots.stages`: 6 = holds the pull test); the median knot time of the tied
episodes; env steps of training per seed (demos' steps for cloning). With at least 3 seeds also the IQM of the
per-seed success rates and its 95 % bootstrap interval (``rliable.metrics.aggregate_iqm``; runs resampled with
replacement, the percentile interval: rliable's bootstrap for one task, drawn here with numpy because
``rliable.library`` does not import with this environment's ``arch``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from knotenv.eval.stats import wilson_interval

BOOTSTRAP_REPS = 2000


def iqm_interval(rates: list[float], reps: int = BOOTSTRAP_REPS, seed: int = 0) -> tuple[float, float, float]:
    """IQM of per-seed success rates and its 95 % bootstrap interval."""
    from rliable import metrics

    x = np.asarray(rates, dtype=float).reshape(-1, 1)
    point = float(metrics.aggregate_iqm(x))
    rng = np.random.default_rng(seed)
    boot = [float(metrics.aggregate_iqm(x[rng.integers(0, len(x), len(x))])) for _ in range(reps)]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return point, float(lo), float(hi)


def aggregate(name: str, runs: list[dict]) -> dict:
    """One table row from the row's per-seed results (``{"seed", "figures", "env_steps", ...}``)."""
    eps = [e for r in runs for e in r["figures"]["per_episode"]]
    wins = sum(bool(e["success"]) for e in eps)
    lo, hi = wilson_interval(wins, len(eps))
    stages = [e["stage"] for e in eps if e.get("stage") is not None]
    times = [e["knot_time"] for e in eps if e["success"] and e.get("knot_time") is not None]
    rates = [r["figures"]["success_rate"] for r in runs]
    out = {
        "row": name,
        "seeds": [r["seed"] for r in runs],
        "episodes": len(eps),
        "successes": wins,
        "success_rate": wins / len(eps),
        "ci95": [lo, hi],
        "per_seed_success": rates,
        "stage_mean": float(np.mean(stages)) if stages else None,
        "knot_time_median": float(np.median(times)) if times else None,
        "env_steps": float(np.mean([r["env_steps"] for r in runs])),
        "demos": runs[0].get("demos", 0),
    }
    if len(runs) >= 3:
        out["iqm"], out["iqm_lo"], out["iqm_hi"] = iqm_interval(rates)
    return out


def external_rows(results_dir: str | Path) -> list[dict]:
    """Rows trained by their own commands, from their docs/results records (PPO on ladder rungs, reverse
    curriculum): success with its Wilson interval as recorded, env steps."""
    out = []
    for path in sorted(Path(results_dir).glob("ppo_*.json")):
        rec = json.loads(path.read_text())
        pol = rec.get("policy") or {}
        if rec.get("kind") not in ("ppo_ladder_rung", "ppo_reverse_curriculum") or not pol.get("episodes"):
            continue
        name = f"ppo-ladder-{rec['rung']}" if rec["kind"] == "ppo_ladder_rung" else "ppo-reverse-curriculum"
        steps = rec.get("num_timesteps") or sum(s.get("num_timesteps") or 0 for s in rec.get("segments") or [])
        out.append(
            {
                "row": name,
                "source": str(path),
                "seeds": [0],
                "episodes": pol["episodes"],
                "successes": pol["successes"],
                "success_rate": pol["success_rate"],
                "ci95": pol["ci95"],
                "stage_mean": None,
                "knot_time_median": None,
                "env_steps": steps or None,
                "demos": 0,
            }
        )
    return out


def _pct(x) -> str:
    return "—" if x is None else f"{100 * x:.1f}"


def markdown(rows: list[dict], header: str) -> str:
    lines = [
        header,
        "",
        "| row | verified knots | success % [95 % Wilson] | IQM % [95 % bootstrap] | mean stage | knot time (s) "
        "| env steps | seeds |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        iqm = f"{_pct(r['iqm'])} [{_pct(r['iqm_lo'])}, {_pct(r['iqm_hi'])}]" if "iqm" in r else "—"
        stage = "—" if r.get("stage_mean") is None else f"{r['stage_mean']:.2f}"
        kt = "—" if r.get("knot_time_median") is None else f"{r['knot_time_median']:.2f}"
        steps = "—" if r.get("env_steps") is None else f"{r['env_steps']:.0f}"
        lines.append(
            f"| {r['row']} | {r['successes']}/{r['episodes']} | {_pct(r['success_rate'])} "
            f"[{_pct(r['ci95'][0])}, {_pct(r['ci95'][1])}] | {iqm} | {stage} | {kt} | {steps} | {len(r['seeds'])} |"
        )
    return "\n".join(lines) + "\n"


__all__ = ["aggregate", "external_rows", "iqm_interval", "markdown"]
