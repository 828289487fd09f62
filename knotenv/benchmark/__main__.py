"""Train and evaluate the learning baselines of a knot into one table.

    python -m knotenv.benchmark --suite symmetric --budget smoke            # the pipeline, in CI (< 3 min)
    nice -n 10 nohup python -m knotenv.benchmark --suite symmetric --budget full --resume &
    python -m knotenv.benchmark --suite symmetric --budget full --from-results  # the table from the stored runs

Each row (knotenv/benchmark/rows.py) trains per seed in ``--work`` and is evaluated by the harness; each
row-seed result is written there as soon as it is done, so ``--resume`` continues an interrupted run. The
table is printed and written as ``benchmark_<suite>_<budget>.json`` (every row-seed's figures, the commit,
the machine) and ``.md`` under ``--out`` (default docs/results for ``full``, the work folder for ``smoke``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
import time
from pathlib import Path

from knotenv.atomic import write_json_atomic
from knotenv.benchmark import budgets, rows, table
from knotenv.machine import machine_info

ROOT = Path(__file__).resolve().parents[2]
KEEP = ("seed", "success", "stage", "knot_time", "knot_class", "failure_reason")  # per-episode fields kept


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m knotenv.benchmark", description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", default="symmetric", help="the knot's suite (default symmetric)")
    p.add_argument("--budget", default="smoke", help=f"one of {list(budgets.BUDGETS)} (default smoke)")
    p.add_argument("--work", help="work folder (default runs/benchmark/<suite>-<budget>)")
    p.add_argument("--out", help="where the table goes (default docs/results for full, the work folder for smoke)")
    p.add_argument("--rows", help="comma-separated row names to run (default all)")
    p.add_argument("--randomize", type=int, help="override the budget's randomization level")
    p.add_argument("--fidelity", help="override the budget's fidelity (standard or fast)")
    p.add_argument("--demos", help="override the budget's demo counts, e.g. 100 or 10,100")
    p.add_argument("--seeds", type=int, help="override the budget's number of training seeds (0, 1, ...)")
    p.add_argument("--eval-episodes", type=int, help="override the budget's evaluation episodes per policy")
    p.add_argument("--resume", action="store_true", help="keep the row-seed results already in --work")
    p.add_argument("--from-results", action="store_true", help="rebuild the table from the stored JSON only")
    return p


def _result_path(work: Path, row: str, seed: int) -> Path:
    return work / "results" / f"{row}_s{seed}.json"


def run_rows(suite: str, budget: budgets.Budget, work: Path, only: list[str] | None, resume: bool) -> list[dict]:
    plan = rows.suite_rows(suite, budget)
    if only:
        unknown = sorted(set(only) - {r.name for r in plan})
        if unknown:
            raise ValueError(f"rows {unknown} are not in the {suite} suite; choose from {[r.name for r in plan]}")
        plan = [r for r in plan if r.name in only]
    if not resume and (work / "results").is_dir() and any((work / "results").iterdir()):
        raise ValueError(f"{work} already holds results; add --resume to keep them, or pick another --work")
    out = []
    for row in plan:
        for seed in budget.seeds if row.learned else budget.seeds[:1]:
            path = _result_path(work, row.name, seed)
            if resume and path.is_file():
                out.append(json.loads(path.read_text()))
                continue
            t0 = time.perf_counter()
            trained = rows.train_row(row, budget, seed, work)
            t1 = time.perf_counter()
            fig = rows.evaluate_row(trained["policy"], budget)
            fig["per_episode"] = [{k: e.get(k) for k in KEEP} for e in fig["per_episode"]]
            res = {"row": row.name, "seed": seed, **trained, "train_wall_s": t1 - t0, "figures": fig}
            res["eval_wall_s"] = time.perf_counter() - t1
            write_json_atomic(path, res)
            print(f"{row.name} seed {seed}: {fig['successes']}/{fig['episodes']} verified", flush=True)
            out.append(res)
    return out


def build_table(suite: str, budget: budgets.Budget, runs: list[dict], out_dir: Path) -> list[dict]:
    names = list(dict.fromkeys(r["row"] for r in runs))
    agg = [table.aggregate(n, [r for r in runs if r["row"] == n]) for n in names]
    return agg + table.external_rows(out_dir)


def with_overrides(budget: budgets.Budget, args) -> tuple[budgets.Budget, str]:
    """The budget with the command line's overrides, and a name suffix that tells such a run apart."""
    over, tag = {}, ""
    if args.randomize is not None:
        if args.randomize not in (0, 1, 2, 3):
            raise ValueError(f"--randomize {args.randomize} is not allowed; choose 0, 1, 2 or 3")
        over["randomize"], tag = args.randomize, f"{tag}_L{args.randomize}"
    if args.fidelity is not None:
        if args.fidelity not in ("standard", "fast"):
            raise ValueError(f"--fidelity {args.fidelity!r} is not allowed; choose standard or fast")
        over["fidelity"], tag = args.fidelity, f"{tag}_{args.fidelity}"
    if args.demos:
        try:
            demos = tuple(int(x) for x in args.demos.split(","))
        except ValueError:
            raise ValueError(f"--demos {args.demos!r}: give counts like 100 or 10,100") from None
        if min(demos) < 1:
            raise ValueError(f"--demos {args.demos!r}: counts must be >= 1")
        over["bc_demos"], tag = demos, f"{tag}_demos{'-'.join(map(str, demos))}"
    if args.seeds is not None:
        if args.seeds < 1:
            raise ValueError(f"--seeds {args.seeds} must be >= 1")
        over["seeds"], tag = tuple(range(args.seeds)), f"{tag}_seeds{args.seeds}"
    if args.eval_episodes is not None:
        if args.eval_episodes < 1:
            raise ValueError(f"--eval-episodes {args.eval_episodes} must be >= 1")
        over["eval_episodes"], tag = args.eval_episodes, f"{tag}_eval{args.eval_episodes}"
    return dataclasses.replace(budget, **over), tag


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    try:
        budget, tag = with_overrides(budgets.get(args.budget), args)
        rows.suite_rows(args.suite, budget)  # the suite's name is checked before anything runs
        work = Path(args.work) if args.work else ROOT / "runs" / "benchmark" / f"{args.suite}-{args.budget}{tag}"
        out_dir = Path(args.out) if args.out else (ROOT / "docs" / "results" if budget.name == "full" else work)
        json_path = out_dir / f"benchmark_{args.suite}_{budget.name}{tag}.json"
        if args.from_results:
            if not json_path.is_file():
                raise ValueError(f"--from-results: {json_path} does not exist; run the benchmark first")
            report = json.loads(json_path.read_text())
            runs = report["runs"]
        else:
            import torch

            torch.set_num_threads(1)
            only = args.rows.split(",") if args.rows else None
            runs = run_rows(args.suite, budget, work, only, args.resume)
            report = {"command": shlex.join(["python", "-m", "knotenv.benchmark", *argv]), "machine": machine_info()}
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    agg = build_table(args.suite, budget, runs, out_dir)
    report.update({"suite": args.suite, "budget": budget.name, "settings": _settings(budget), "table": agg})
    report["runs"] = runs
    git = report["machine"].get("git") or {}
    header = (
        f"Benchmark `{args.suite}`, budget `{budget.name}{tag}`: level {budget.randomize}, {budget.fidelity} fidelity, "
        f"{budget.eval_episodes} episodes per policy from the standard reset, seeds {budget.eval_seed}+; commit "
        f"{git.get('commit')}{' (uncommitted changes)' if git.get('dirty') else ''}. Command: `{report['command']}`"
    )
    md = table.markdown(agg, header)
    print(md)
    if not args.from_results or args.out:
        write_json_atomic(json_path, report)
    json_path.with_suffix(".md").parent.mkdir(parents=True, exist_ok=True)
    json_path.with_suffix(".md").write_text(md)
    print(f"wrote {json_path} and {json_path.with_suffix('.md')}")
    return 0


def _settings(b: budgets.Budget) -> dict:
    return dataclasses.asdict(b)


if __name__ == "__main__":
    raise SystemExit(main())
