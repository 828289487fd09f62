"""Hyperparameter sweeps with Ray Tune over the training config.

    python -m knotenv.cli.sweep --config configs/sweep_residual.yaml
    python -m knotenv.cli.sweep --config configs/sweep_residual.yaml sweep.trials=8 sweep.address=auto

A sweep YAML has three sections: ``sweep`` (see :class:`SweepSection`), ``overrides`` (training keys
applied to every trial, as ``train.py key=value``) and ``search`` (training keys sampled per trial:
``{uniform: [lo, hi]}``, ``{loguniform: [lo, hi]}`` or ``{choice: [a, b, ...]}``). Every trial is a
normal ``train.py`` run folder under ``<sweep folder>/trials/``; its objective is the success rate of
the trained policy in the harness run at the end of training (``final_eval``, ``eval.json``). The
sweep folder gets ``sweep.json`` (every trial: parameters, success rate with its episode count and
95 % Wilson interval, run folder) and ``best_config.yaml`` (the best trial's resolved training
config, for ``train.py --config``), both written atomically. Ranking: success rate, then mean return
of the final evaluation, then trial order.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from knotenv.cli.common import fail, make_parser
from knotenv.configtree import ConfigError, F, apply_overrides, check_value, load_yaml, parse_kv
from knotenv.distributed import NoRayCluster

KINDS = ("uniform", "loguniform", "choice")
# Every trial's final evaluation runs in the trial's own process: a trial is one Tune task holding
# sweep.cpus_per_trial CPUs, which has no room for Ray workers of its own (the main job's config has 2),
# nor for a background baseline evaluation beside its training.
TRIAL_OVERRIDES = {"final_eval.workers": 0, "final_eval.baseline_during_training": False}


@dataclass
class SweepSection:
    name: str = F("sweep", doc="sweep folder name prefix: <out>/<name>-<date>-<time>")
    base: list = field(default_factory=list, metadata={"doc": "training YAMLs the trials start from (in order)"})
    out: str = F("runs/sweeps", doc="where sweep folders go (relative to the working directory)")
    trials: int = F(4, 1, 10_000, "number of sampled configs")
    max_concurrent: int = F(2, 1, 1024, "trials running at once")
    cpus_per_trial: float = F(1.0, 0.1, 256.0, "Ray CPUs reserved per trial")
    seed: int = F(0, 0, 2**31 - 1, "random state of the search (which configs are sampled)")
    address: str = F("local", doc="Ray cluster: local | auto | HOST:PORT")


@dataclass
class SweepConfig:
    sweep: SweepSection
    overrides: dict[str, Any]
    search: dict[str, tuple[str, list]]
    source: str = ""


def _check_dist(key: str, spec) -> tuple[str, list]:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in KINDS:
        raise ConfigError(
            f"search.{key}={spec!r}: give one of {{uniform: [lo, hi]}}, {{loguniform: [lo, hi]}}, "
            "{choice: [a, b, ...]}"
        )
    kind, args = next(iter(spec.items()))
    if not isinstance(args, list) or not args:
        raise ConfigError(f"search.{key}.{kind}={args!r} must be a non-empty list")
    if kind != "choice":
        ok = len(args) == 2 and all(isinstance(a, (int, float)) and math.isfinite(a) for a in args)
        if not ok or not args[0] < args[1] or (kind == "loguniform" and args[0] <= 0):
            rule = "0 < lo < hi" if kind == "loguniform" else "lo < hi"
            raise ConfigError(f"search.{key}.{kind}={args!r} must be [lo, hi] with {rule}")
    return kind, list(args)


def _corners(search: dict[str, tuple[str, list]]) -> list[dict[str, Any]]:
    """Every value a trial can take at the ends of each range (each choice), one key at a time."""
    out = []
    for key, (kind, args) in search.items():
        for v in args if kind == "choice" else (args[0], args[1]):
            out.append({key: v})
    return out


def load_sweep(path: str | Path, cli: list[str] | None = None) -> SweepConfig:
    """Read and check a sweep YAML (plus ``sweep.*`` / training ``key=value`` items from the command line).

    Every trial config is checked before anything runs: the base configs with the overrides, and with
    each end of every searched range, through :func:`knotenv.training.config.resolve`.
    """
    from knotenv.training.config import resolve

    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a sweep config must be a mapping with sweep, overrides and search")
    unknown = sorted(set(data) - {"sweep", "overrides", "search"})
    if unknown:
        raise ConfigError(f"{path}: unknown sections {unknown}; allowed: sweep, overrides, search")
    sec = SweepSection()
    extra = parse_kv(cli or [])
    sweep_kv = {k: v for k, v in extra.items() if k.startswith("sweep.")}
    try:
        apply_overrides(sec, {**dict(data.get("sweep") or {}), **{k[6:]: v for k, v in sweep_kv.items()}})
    except ConfigError as e:
        raise ConfigError(f"sweep: {e}") from None
    _check_section(sec)
    root = Path(path).resolve().parent
    sec.base = [str(_find(b, root)) for b in sec.base]
    overrides = {**dict(data.get("overrides") or {}), **{k: v for k, v in extra.items() if k not in sweep_kv}}
    search = {k: _check_dist(k, v) for k, v in dict(data.get("search") or {}).items()}
    if not search:
        raise ConfigError(f"{path}: search is empty; name at least one training key to sample")
    clash = sorted(set(search) & set(overrides))
    if clash:
        raise ConfigError(f"{clash} are both searched and overridden; keep each key in one place")
    if "final_eval.workers" in search or overrides.get("final_eval.workers", 0) != 0:
        raise ConfigError(
            "final_eval.workers must be 0 in a sweep: each trial is one Tune task and runs its final evaluation "
            "in its own process"
        )
    if "final_eval.baseline_during_training" in search or overrides.get("final_eval.baseline_during_training"):
        raise ConfigError(
            "final_eval.baseline_during_training must be false in a sweep: a trial's CPUs have no room for a "
            "background evaluation beside its training"
        )
    overrides = {**TRIAL_OVERRIDES, **overrides}
    for corner in [{}, *_corners(search)]:
        try:
            resolve(*sec.base, overrides, corner)
        except ConfigError as e:
            raise ConfigError(f"a trial config would be refused ({corner or 'overrides'}): {e}") from None
    return SweepConfig(sec, overrides, search, str(path))


def _find(base: str, root: Path) -> Path:
    for cand in (Path(base), root / base, root.parent / base):
        if cand.is_file():
            return cand.resolve()
    raise ConfigError(f"sweep.base: {base!r} not found (relative to the working directory or {root})")


def _check_section(sec: SweepSection) -> None:
    import dataclasses

    from knotenv.distributed import check_address

    for f in dataclasses.fields(sec):
        if f.name != "base":
            check_value(f"sweep.{f.name}", f, getattr(sec, f.name))
    if not isinstance(sec.base, list) or not sec.base or not all(isinstance(b, str) for b in sec.base):
        raise ConfigError(f"sweep.base={sec.base!r} must be a non-empty list of training YAML paths")
    try:
        check_address(sec.address)
    except ValueError as e:
        raise ConfigError(f"sweep.address: {e}") from None


# ---------------------------------------------------------------------- one trial (runs in a Tune worker)
def run_trial(params: dict, *, base: list[str], overrides: dict, trials_dir: str) -> None:
    """Train one sampled config into its own run folder; report the harness's success rate."""
    from ray import tune

    from knotenv.training.config import resolve
    from knotenv.training.trainer import run as train_run

    cfg = resolve(*base, overrides, params)
    run = Path(trials_dir) / tune.get_context().get_trial_name()
    cmd = shlex.join(
        ["python", "train.py", *[x for b in base for x in ("--config", b)], "--run-dir", str(run)]
        + [f"{k}={v}" for k, v in {**overrides, **params}.items()]
    )
    t0 = time.perf_counter()
    train_run(cfg, run, command=cmd)
    import json

    report = json.loads((run / "eval.json").read_text())
    fig = report["policies"][str(run / "model.zip")]
    metrics = {
        "success_rate": fig["success_rate"],
        "ci95": fig["ci95"],
        "episodes": fig["episodes"],
        "return_mean": fig["return_mean"],
        "run_dir": str(run),
        "wall_s": time.perf_counter() - t0,
    }
    tune.report(metrics)  # once, at the trial's end: the objective is the final harness run


def _space(search: dict[str, tuple[str, list]]):
    from ray import tune

    make = {"uniform": lambda a: tune.uniform(*a), "loguniform": lambda a: tune.loguniform(*a), "choice": tune.choice}
    return {k: make[kind](args) for k, (kind, args) in search.items()}


def rank(trials: list[dict]) -> list[dict]:
    """Finished trials, best first: success rate, then mean return, then trial order."""
    done = [t for t in trials if t.get("success_rate") is not None]
    return sorted(done, key=lambda t: (-t["success_rate"], -(t["return_mean"] or -math.inf), t["index"]))


def run_sweep(sc: SweepConfig, out_dir: Path | None = None, command: str = "") -> dict:
    """Run the Tune search; write ``sweep.json`` and ``best_config.yaml`` into the sweep folder."""
    from knotenv.distributed import connect

    ray = connect(sc.sweep.address)
    from ray import tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    from knotenv.training import run_dir as rd
    from knotenv.training.config import resolve, to_resolved_dict

    s = sc.sweep
    out = Path(out_dir) if out_dir else Path(s.out) / f"{s.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    out = out.resolve()
    if (out / "sweep.json").exists():
        raise ConfigError(f"{out} already holds a sweep; pick a new folder")
    trials_dir = out / "trials"
    trials_dir.mkdir(parents=True, exist_ok=True)
    trainable = tune.with_resources(
        tune.with_parameters(run_trial, base=s.base, overrides=sc.overrides, trials_dir=str(trials_dir)),
        {"cpu": s.cpus_per_trial},
    )
    tuner = tune.Tuner(
        trainable,
        param_space=_space(sc.search),
        tune_config=tune.TuneConfig(
            metric="success_rate",
            mode="max",
            num_samples=s.trials,
            max_concurrent_trials=s.max_concurrent,
            search_alg=BasicVariantGenerator(random_state=s.seed),
        ),
        run_config=tune.RunConfig(name="tune", storage_path=str(out), verbose=1),
    )
    t0 = time.perf_counter()
    grid = tuner.fit()
    wall = time.perf_counter() - t0
    trials = []
    for i, res in enumerate(sorted(grid, key=lambda r: r.path)):
        m = res.metrics or {}
        params = {k: res.config[k] for k in sc.search}
        trials.append(
            {
                "index": i,
                "params": params,
                "success_rate": m.get("success_rate"),
                "ci95": m.get("ci95"),
                "episodes": m.get("episodes"),
                "return_mean": m.get("return_mean"),
                "run_dir": m.get("run_dir"),
                "wall_s": m.get("wall_s"),
                "error": None if res.error is None else str(res.error).splitlines()[0],
            }
        )
    ranked = rank(trials)
    best = ranked[0] if ranked else None
    summary = {
        "command": command,
        "config": sc.source,
        "sweep": {k: getattr(s, k) for k in ("name", "base", "trials", "max_concurrent", "cpus_per_trial", "seed")},
        "overrides": sc.overrides,
        "search": {k: {kind: args} for k, (kind, args) in sc.search.items()},
        "objective": "success rate of the trained policy in the final harness evaluation (final_eval)",
        "wall_s": wall,
        "cluster_cpus": ray.cluster_resources().get("CPU"),
        "trials": trials,
        "best": best,
    }
    if best is not None:
        cfg = resolve(*s.base, sc.overrides, best["params"])
        header = (
            f"# best of {len(trials)} trials of sweep {out.name}: success {100 * best['success_rate']:.0f} % over "
            f"{best['episodes']} episodes (95 % CI {100 * best['ci95'][0]:.0f}-{100 * best['ci95'][1]:.0f} %)\n"
            f"# run folder: {best['run_dir']}\n# use: python train.py --config {out / 'best_config.yaml'}\n"
        )
        rd.write_yaml(out / "best_config.yaml", to_resolved_dict(cfg), header=header)
        summary["best_config"] = str(out / "best_config.yaml")
    rd.write_json(out / "sweep.json", summary)
    return summary


# ---------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    p = make_parser("python -m knotenv.cli.sweep", __doc__)
    p.add_argument("--config", required=True, metavar="YAML", help="sweep config (e.g. configs/sweep_residual.yaml)")
    p.add_argument("--out-dir", metavar="DIR", help="sweep folder (default <sweep.out>/<sweep.name>-<date>-<time>)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="sweep.* keys or training keys for every trial")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    try:
        sc = load_sweep(args.config, args.overrides)
        from knotenv.distributed import require_ray

        require_ray()
        summary = run_sweep(sc, args.out_dir, command=shlex.join(["python", "-m", "knotenv.cli.sweep", *argv]))
    except (ConfigError, ValueError) as e:
        return fail("sweep: error", e)
    except NoRayCluster as e:
        return fail("sweep: error", e.line("sweep.address=local"), 1)
    best = summary["best"]
    if best is None:
        print("sweep: no trial finished; see sweep.json", file=sys.stderr)
        return 1
    print(
        f"best: {best['params']} success {100 * best['success_rate']:.0f} % over {best['episodes']} episodes "
        f"(95 % CI {100 * best['ci95'][0]:.0f}-{100 * best['ci95'][1]:.0f} %); wrote {summary['best_config']}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
