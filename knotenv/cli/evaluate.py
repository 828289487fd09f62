"""Evaluate policies side by side: ``python -m knotenv.cli.evaluate`` or ``knotenv-eval``.

    python -m knotenv.cli.evaluate --policy scripted-symmetric --policy random --episodes 20 --json eval.json
    python -m knotenv.cli.evaluate --episodes 200 --randomize 1 --fidelity fast --ray --workers 8

Episode ``i`` of every policy uses seed ``SEED + i``; the report (one table, optionally JSON) is
:func:`knotenv.eval.harness.evaluate`'s. See ``docs/how-to/evaluate.md``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Any

from knotenv.cli.common import add_ray_argument, fail, make_parser
from knotenv.config import flatten, load_yaml, parse_kv
from knotenv.distributed import NoRayCluster
from knotenv.distributed.ray_eval import EXECUTOR  # noqa: F401  (the "ray" executor, registered on import)
from knotenv.eval.harness import DEFAULT_ENV, evaluate
from knotenv.viz.serve import add_bind_argument, set_default_bind

PROG = "python -m knotenv.cli.evaluate"


def build_parser() -> argparse.ArgumentParser:
    p = make_parser(PROG, __doc__)
    p.add_argument(
        "--policy",
        action="append",
        dest="policies",
        metavar="SPEC",
        help="scripted-symmetric | scripted-asymmetric | random | PATH.zip (repeatable; default scripted-symmetric)",
    )
    p.add_argument("--env", default=DEFAULT_ENV, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument("--episodes", type=int, default=20, help="episodes per policy (default 20)")
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed SEED+i (default 0)")
    p.add_argument(
        "--randomize",
        type=int,
        default=0,
        help="randomization level 0-3; 3 adds sensing and drive disturbances (default 0)",
    )
    p.add_argument("--fidelity", default="standard", help="standard | fast (default standard)")
    p.add_argument("--config", metavar="PATH", help="YAML config overrides")
    p.add_argument("--json", metavar="OUT", help="write the report as JSON (atomically)")
    p.add_argument("--rerun", metavar="OUT.rrd|spawn|serve", help="record episodes with rerun")
    p.add_argument("--rerun-episodes", type=int, metavar="K", help="record only the first K episodes")
    add_bind_argument(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_ray_argument(p, "run the episodes on Ray workers")
    p.add_argument("--workers", type=int, metavar="N", help="with --ray: N workers (default one per cluster CPU)")
    p.add_argument(
        "--hold-test",
        choices=("catalog", "bare", "woven", "both"),
        help="the hold test (task.hold_test): the knot's catalog entry's (default), bare, woven, or both (each "
        "knot runs both; its catalog test decides success; the table gives each test's held count)",
    )
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides, e.g. task.time_limit=2.0")
    return p


def merged_config(path: str | None, overrides: list[str]) -> dict[str, Any] | None:
    """A YAML file's env overrides (its ``env:`` section if it has one) updated by ``key=value`` items."""
    out: dict[str, Any] = {}
    if path:
        data = load_yaml(path)
        out.update(flatten(data["env"] if isinstance(data.get("env"), dict) else data))
    out.update(parse_kv(overrides))
    return out or None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    try:
        set_default_bind(args.rerun_bind)
        overrides = list(args.overrides) + ([f"task.hold_test={args.hold_test}"] if args.hold_test else [])
        config = merged_config(args.config, overrides)
        evaluate(
            args.policies or ["scripted-symmetric"],
            args.env,
            args.episodes,
            args.seed,
            args.randomize,
            args.fidelity,
            config=config,
            json_out=args.json,
            rerun=args.rerun,
            rerun_episodes=args.rerun_episodes,
            progress=not args.no_progress,
            command=shlex.join(["python", "-m", "knotenv.cli.evaluate", *argv]),
            ray=args.ray,
            workers=args.workers,
        )
    except ValueError as e:  # ConfigError is a ValueError
        return fail("error", e)
    except NoRayCluster as e:
        return fail("error", e.line("`--ray` alone"), 1)
    if args.json:
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
