"""Rich tables of a :mod:`knotenv.bench` result."""

from __future__ import annotations

import sys

from rich.console import Console
from rich.table import Table

ROWS = (  # (figure key in episodes[fid]["figures"], label, unit, format)
    ("physics_steps_per_s", "raw physics (mj_step)", "steps/s", "{:.0f}"),
    ("physics_steps_per_cpu_s", "raw physics per CPU second", "steps/s", "{:.0f}"),
    ("env_steps_per_s", "env.step", "steps/s", "{:.1f}"),
    ("env_overhead", "env overhead (wall)", "×", "{:.3f}"),
    ("env_overhead_cpu", "env overhead (CPU time)", "×", "{:.3f}"),
    ("rtf", "real-time factor", "sim s / wall s", "{:.3f}"),
    ("rtf_cpu", "real-time factor per CPU second", "sim s / CPU s", "{:.3f}"),
    ("knots_per_core_hour", "verified knots per core-hour", "1/h", "{:.0f}"),
    ("knots_per_cpu_hour", "verified knots per CPU hour", "1/h", "{:.0f}"),
    ("python_share", "Python share of env.step", "", "{:.3f}"),
)


def _cell(s: dict, fmt: str) -> str:
    """``median`` alone for one run, else ``median (min–max)``."""
    if s["runs"] == 1:
        return fmt.format(s["median"])
    return f"{fmt.format(s['median'])} ({fmt.format(s['min'])}–{fmt.format(s['max'])})"


def print_tables(res: dict, console: Console | None = None):
    con = console or (Console() if sys.stdout.isatty() else Console(width=120))
    eps = res["episodes"]
    t = Table(title=f"knotenv bench ({res['mode']}): scripted symmetric knot — median (min–max)")
    t.add_column("figure")
    t.add_column("unit")
    for fid in eps:
        t.add_column(
            f"{fid} (dt {eps[fid]['timestep']:g} s × {eps[fid]['frame_skip']}, n={eps[fid]['episodes']})",
            justify="right",
        )
    for key, label, unit, fmt in ROWS:
        t.add_row(label, unit, *[_cell(eps[fid]["figures"][key], fmt) for fid in eps])
    t.add_row("knots verified", "", *[f"{eps[f]['successes']}/{eps[f]['episodes']}" for f in eps])
    prof = res["profile"]
    t.add_row(
        "mj_step: collision / constraint / rest",
        "share",
        *[
            f"{prof[f]['collision_share']:.2f} / {prof[f]['constraint_share']:.2f} / {prof[f]['rest_share']:.2f}"
            for f in eps
        ],
    )
    con.print(t)
    if res.get("levers"):
        lv = Table(title="level 1, pre-#12 speed levers vs current defaults, interleaved in lockstep (CPU s per sim s)")
        for c in ("fidelity", "seeds", "pre-#12", "current", "speed-up", "knots pre/current", "knots per CPU hour"):
            lv.add_column(c, justify="right")
        for fid, r in res["levers"].items():
            lv.add_row(
                fid,
                str(len(r["seeds"])),
                f"{r['old_cpu_per_sim_s']:.3f}",
                f"{r['new_cpu_per_sim_s']:.3f}",
                f"{r['speedup']:.3f}×",
                f"{r['old_successes']}/{r['episodes']} → {r['new_successes']}/{r['episodes']}",
                f"{r['new_knots_per_cpu_hour']:.0f}",
            )
        con.print(lv)
    for key, old in (("fast_model", "20 segments"), ("standard_model", "24 uniform segments")):
        m = res.get(key)
        if m:
            con.print(
                f"{key.replace('_', ' ')}, {old} at 0.2 ms -> now, interleaved, level 1, {len(m['seeds'])} seed(s): "
                f"{m['speedup']:.3f}x less CPU per sim second; knots {m['old_successes']}/{m['episodes']} -> "
                f"{m['new_successes']}/{m['episodes']}"
            )

    p = Table(title="vec-env throughput (scripted policy), env steps/s over all envs — median (min–max)")
    for c in ("fidelity", "DummyVecEnv(1)", "SubprocVecEnv(1)", "SubprocVecEnv(2)", "2 env / 1 env"):
        p.add_column(c, justify="right")
    for fid, blk in res["parallel"].items():
        lay = blk["layouts"]
        p.add_row(
            fid,
            *[_cell(lay[k]["env_steps_per_s"], "{:.1f}") for k in ("dummy_1", "subproc_1", "subproc_2")],
            f"{blk['ratio_2env_vs_1env']:.2f}",
        )
    con.print(p)
    cs = res.get("core_scaling")
    if cs:
        con.print(
            f"core scaling ({cs['fidelity']}, bare mj_step, {cs['scaling']['runs']} window(s)): 2 processes do "
            f"{_cell(cs['scaling'], '{:.2f}')}x the work of 1 (1 process "
            f"{cs['single_env_steps_per_s']['median']:.0f} env steps/s)"
        )

    tr = res.get("training")
    if tr:
        tt = Table(title=f"training (configs/ppo_residual_async.yaml, {tr['rollouts']} PPO rollout(s)), env steps/s")
        cols = ("sub-envs", "vec env", "rollout", "env steps", "wall s", "env steps/s", "after 1st rollout")
        for c in (*cols, "CPU ms/step: learner", "sub-envs"):
            tt.add_column(c, justify="right")
        for blk in tr["layouts"].values():
            env_ms = blk.get("env_cpu_ms_per_step")
            tt.add_row(
                str(blk["n_envs"]),
                blk["vec_env"],
                blk.get("rollout", "lockstep"),
                str(blk["env_steps"]),
                f"{blk['wall_s']:.1f}",
                f"{blk['env_steps_per_s']:.1f}",
                f"{blk.get('env_steps_per_s_after_first_rollout', float('nan')):.1f}",
                f"{blk.get('learner_cpu_ms_per_step', float('nan')):.2f}",
                "—" if env_ms is None else f"{env_ms:.2f}",
            )
        con.print(tt)

    m = Table(title="memory per env (RSS growth, fresh process), MB — median (min–max)")
    for c in ("fidelity", "first env", "another env"):
        m.add_column(c, justify="right")
    for fid, blk in res["memory"].items():
        m.add_row(fid, _cell(blk["first_env_peak_mb"], "{:.1f}"), _cell(blk["second_env_peak_mb"], "{:.1f}"))
    con.print(m)

    cg = res["cost_growth"]
    s = Table(title=f"cost growth ({cg['fidelity']}): bare mj_step from a mid-knot state, medians")
    for c in ("sweep", "count", "steps/s", "µs/step", "CPU µs/step", "ncon", "timed from / skipped"):
        s.add_column(c, justify="right" if c not in ("sweep", "timed from / skipped") else "left")
    for name in ("segments", "warps"):
        blk = cg[name]
        for pt in blk["points"]:
            if "skipped" in pt:
                s.add_row(
                    f"{pt['key']}={pt['value']}",
                    str(pt["count"]),
                    "-",
                    "-",
                    "-",
                    "-",
                    f"skipped: {pt['skipped'].split(':')[0]}",
                )
            else:
                s.add_row(
                    f"{pt['key']}={pt['value']}",
                    str(pt["count"]),
                    f"{pt['physics_steps_per_s']['median']:.0f}",
                    f"{pt['time_per_step_s']['median'] * 1e6:.0f}",
                    f"{pt['cpu_time_per_step_s']['median'] * 1e6:.0f}",
                    str(pt["model"]["ncon"]),
                    pt["state_short"] + ("" if pt["finite"] else " (went unstable)"),
                )
        fmt = lambda x: "-" if x is None else f"{x:.2f}"
        s.add_row(f"{name}: log-log slope", "", "", fmt(blk["loglog_slope"]), fmt(blk["loglog_slope_cpu"]), "", "")
    con.print(s)
    load = res["load"]
    con.print(
        f"load average at start {load.get('start')}, at end {load.get('end')}; "
        f"{res['machine']['cpu_model']}, {res['machine']['cpu_count']} cores; took {res['duration_s']:.0f} s"
    )
