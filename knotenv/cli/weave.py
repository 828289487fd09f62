"""Weave a carpet patch end to end: ``python -m knotenv.cli.weave --pattern star --rows 4 --knots 6``.

Runs ``knotenv/LoomCycle-v0`` with a knot policy (the scripted symmetric knot by
default), prints one line per knot and a summary table, and optionally writes a
JSON report (``--json``), the woven patch beside the target (``--image``) and a
Rerun recording (``--rerun out.rrd | spawn | serve``). Every file is written
atomically. See ``docs/how-to/weave.md``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import gymnasium as gym
from tqdm import tqdm

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.config import FIDELITIES, ConfigError, flatten, load_yaml, parse_kv
from knotenv.envs.loom_cycle import LOOM_MECHANISMS
from knotenv.envs.randomize import LEVELS
from knotenv.eval.episode import run_episode
from knotenv.knots import catalog
from knotenv.loom.patterns import PatternError, atomic_write, cell_ok
from knotenv.loom.render import render_carpet, save_image
from knotenv.policies.loading import builtin_names, load_policy
from knotenv.viz.serve import add_bind_argument, set_default_bind


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m knotenv.cli.weave", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--pattern",
        default="star",
        help="built-in motif (star, eye, rams_horn, tree_of_life, hook, chest) or a .txt / .png pattern file",
    )
    p.add_argument("--rows", type=int, default=None, help="rows (built-ins: default 4; files: their own size)")
    p.add_argument("--knots", type=int, default=None, help="knots per row (built-ins: default 6)")
    p.add_argument("--palette", default=None, help="comma-separated #rrggbb colours (or dye names) for the tubes")
    p.add_argument(
        "--policy",
        default=None,
        help=f"{' | '.join(builtin_names())} | path to an SB3 .zip (default: the --knot's scripted policy, else "
        "scripted-symmetric)",
    )
    p.add_argument(
        "--knot",
        choices=[*catalog.names(), *sorted(catalog.aliases())],
        default=None,
        help="knot env to wrap, by name or alias (persian = asymmetric; default: asymmetric for "
        "scripted-asymmetric, else symmetric)",
    )
    p.add_argument("--randomize", type=int, default=0, choices=sorted(LEVELS))
    p.add_argument("--fidelity", default="fast", choices=FIDELITIES)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", default=None, help="knot env YAML overrides")
    p.add_argument("--loom-config", default=None, help="loom YAML overrides (e.g. configs/loom.yaml)")
    p.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="loom config overrides, e.g. heddle.drive.speed=0.2"
    )
    p.add_argument("--json", default=None, metavar="OUT.json")
    p.add_argument("--image", default=None, metavar="OUT.png")
    p.add_argument("--rerun", default=None, metavar="OUT.rrd|spawn|serve")
    add_bind_argument(p)
    p.add_argument("--quiet", action="store_true", help="no per-knot lines")
    args = p.parse_args(argv)
    if args.policy is None:  # the knot's own scripted policy (--knot persian ties Persian knots)
        args.policy = catalog.get(catalog.resolve(args.knot)).policy_name if args.knot else "scripted-symmetric"
    return args


def _loom_config(args) -> dict | None:
    """The loom YAML (if any) plus ``--set`` overrides, as one dict of dotted keys."""
    over = flatten(load_yaml(args.loom_config)) if args.loom_config else {}
    over.update(parse_kv(args.set))
    return over or None


def make_env(args):
    by_policy = catalog.by_policy_name(args.policy)
    default = by_policy.name if by_policy is not None else catalog.names()[0]
    knot = catalog.resolve(args.knot) if args.knot else default
    palette = [c.strip() for c in args.palette.split(",")] if args.palette else None
    return gym.make(
        "knotenv/LoomCycle-v0",
        knot_env_id=catalog.get(knot).env_id,
        pattern=args.pattern,
        rows=args.rows,
        knots=args.knots,
        palette=palette,
        randomize=args.randomize,
        fidelity=args.fidelity,
        config=args.config,
        loom_config=_loom_config(args),
        obs_mode="knot" if str(args.policy).endswith(".zip") else "full",
    )


class _KnotPrinter:
    """Episode hook: one line per finished knot."""

    def on_step(self, env, obs, action, reward, info, policy):
        if info.get("knot_done"):
            _print_knot(info)


class _Progress:
    """Episode hook: a progress bar over the patch's knots (stderr), with the knots right so far."""

    def __init__(self, total: int, quiet_lines: bool):
        self.bar = tqdm(total=total, unit="knot", desc="weaving", file=sys.stderr, leave=True, dynamic_ncols=True)
        self.ok = 0
        self.lines = not quiet_lines

    def on_step(self, env, obs, action, reward, info, policy):
        if info.get("knot_done"):
            done = [c for row in info["carpet"] for c in row if c is not None]
            self.ok = sum(cell_ok(c) for c in done)
            if self.lines:
                self.bar.clear()
                _print_knot(info)
            self.bar.set_postfix(ok=self.ok, loom_s=f"{info['loom']['loom_time']:.1f}")
            self.bar.update(len(done) - self.bar.n)

    def close(self):
        self.bar.close()


def run(args) -> dict:
    env = make_env(args)
    loom = env.unwrapped
    policy = load_policy(args.policy, env)
    rec = None
    if args.rerun:
        from knotenv.viz import EpisodeRecorder  # lazy: pulls in rerun

        target_hex = [[loom.pattern.palette[int(v)] for v in row] for row in loom.pattern.grid]
        rec = EpisodeRecorder(args.rerun, f"weave-{loom.pattern.name}", target_pattern=target_hex)
    progress = _Progress(loom.pattern.rows * loom.pattern.knots, quiet_lines=args.quiet)
    hooks = [h for h in (rec, progress) if h is not None]
    try:
        ep = run_episode(env, policy, seed=args.seed, hooks=hooks)
    finally:
        progress.close()
        if rec:
            rec.close()
    info, wall = ep.info, ep.wall_time
    s = info["summary"]
    report = {
        "command": "python -m knotenv.cli.weave " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        "pattern": loom.pattern.name,
        "rows": loom.pattern.rows,
        "knots": loom.pattern.knots,
        "policy": args.policy,
        "fidelity": args.fidelity,
        "randomize": args.randomize,
        "seed": args.seed,
        **{
            k: s[k]
            for k in (
                "pattern_fidelity",
                "knots_per_minute",
                "knots_per_minute_with_pull_test",
                "seconds_per_knot",
                "row_time_mean",
                "row_times",
                "loom_time",
                "pull_test_time",
                "pull_test_counted",
                "time_shares",
                "times",
                "loads",
                "knots_ok",
                "knots_total",
                "knots_done",
                "failures",
                "fault_events",
                "busy_times",
                "pile_prep_hidden_time",
            )
        },
        "faults_config": {k: v for k, v in vars(loom.lc.faults).items()},
        "overlap_pile_prep": loom.lc.sim.overlap_pile_prep,
        "fault": s["fault"],
        "fault_cause": s["fault_cause"],
        "failure_reason": info.get("failure_reason"),
        "carpet": info["carpet"],
        "target": {"grid": loom.pattern.grid.tolist(), "palette": loom.pattern.palette},
        "wall_time": wall,
    }
    if args.json:
        atomic_write(args.json, lambda tmp: Path(tmp).write_text(json.dumps(report, indent=2, default=str)))
    if args.image:
        save_image(render_carpet(info["carpet"], loom.pattern), args.image)
    env.close()
    return report


def _print_knot(info: dict):
    """One line for the knot that just finished (the latest cell of the carpet)."""
    done = [(c["finished_at"], r, k, c) for r, row in enumerate(info["carpet"]) for k, c in enumerate(row) if c]
    _, r, k, c = max(done, key=lambda x: x[0])
    ok = "ok" if cell_ok(c) else f"FAILED ({c['failure_reason'] or 'wrong colour'})"
    print(
        f"  row {r} knot {k}: class={c['class']} holds={c['holds']} colour {c['color']} (target "
        f"{c['target_color']}) {c['time']:.2f} s  {ok}   loom time {info['loom']['loom_time']:.1f} s",
        flush=True,
    )


def print_summary(r: dict):
    print(
        f"\nwoven {r['pattern']} {r['rows']} rows × {r['knots']} knots ({r['policy']}, fidelity {r['fidelity']}, "
        f"randomize {r['randomize']})"
    )
    rows = [
        ("pattern fidelity", f"{100 * r['pattern_fidelity']:.1f} % ({r['knots_ok']}/{r['knots_total']})"),
        (
            "loom sim time",
            f"{r['loom_time']:.2f} s (pull test {'in' if r['pull_test_counted'] else 'not in'} it: "
            f"{r['pull_test_time']:.2f} s)",
        ),
        (
            "throughput",
            f"{r['knots_per_minute']:.1f} knots/min ({r['knots_per_minute_with_pull_test']:.1f} with the pull test)",
        ),
        ("time per knot", f"{r['seconds_per_knot']:.2f} s" if r["seconds_per_knot"] else "-"),
        ("row time (mean)", f"{r['row_time_mean']:.2f} s" if r["row_time_mean"] else "-"),
    ]
    for name, v in rows:
        print(f"  {name:<18} {v}")
    print(
        "  time shares       "
        + "  ".join(
            f"{m} {100 * r['time_shares'][m]:.1f}%" for m in (*LOOM_MECHANISMS, "knot") if m in r["time_shares"]
        )
    )
    if r.get("failures"):
        print("  failures          " + "  ".join(f"{k}: {v}" for k, v in r["failures"].items()))
    ev = {k: v for k, v in r.get("fault_events", {}).items() if v}
    if ev:
        print("  injected faults   " + "  ".join(f"{k}: {v}" for k, v in ev.items()))
    if r.get("fault"):
        print(f"  FAULT: {r['fault']}")
    print(f"  wall time         {r['wall_time']:.1f} s")


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        set_default_bind(args.rerun_bind)
        report = run(args)
    except (ConfigError, PatternError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print_summary(report)
    if args.json:
        print(f"  json              {args.json}")
    if args.image:
        print(f"  image             {args.image}")
    return 1 if report["fault"] else 0


if __name__ == "__main__":
    sys.exit(main())
