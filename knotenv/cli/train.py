"""Train a PPO or SAC policy on a knot env (residual on a scripted knot, or from scratch).

``python train.py`` (the repository's entry point), ``knotenv-train`` and ``python -m knotenv.cli.train``
are the same command::

    python train.py --config configs/default.yaml
    python train.py --config configs/ppo_residual.yaml --total-timesteps 10000 train.randomize=2
    python train.py --resume runs/default-20250101-120000          # continue an interrupted run
    python train.py --config configs/default.yaml --rerun final.rrd final_eval.workers=0 # record the final evaluation

The config (YAML over the typed defaults of ``knotenv.training.config``, then
the flags, then ``key=value`` overrides) is checked completely before anything
runs; a bad key or value exits with status 2 and a message naming the field.
See ``docs/tutorials/train-and-evaluate.md``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from knotenv.cli.common import fail, make_parser
from knotenv.distributed import NoRayCluster

ROOT = Path(__file__).resolve().parents[2]  # the repository: configs/ and runs/ live there
DEFAULT_CONFIG = ROOT / "configs" / "default.yaml"
# on --resume only these may differ from the run's own config.yaml (they do not change what is learned)
# (vec_env and the ray_* keys only say where the same sub-envs run: a run may resume on a Ray cluster)
RESUME_KEYS = (
    "train.total_timesteps",
    "train.progress_bar",
    "train.verbose",
    "final_eval.",
    "train.vec_env",
    "train.ray_",
)


def build_parser() -> argparse.ArgumentParser:
    from knotenv.viz.serve import add_bind_argument

    p = make_parser("python train.py", __doc__)
    p.add_argument(
        "--config",
        action="append",
        metavar="YAML",
        help=f"training config; repeat to layer several (default {DEFAULT_CONFIG.relative_to(ROOT)})",
    )
    p.add_argument("--total-timesteps", type=int, metavar="N", help="= train.total_timesteps")
    p.add_argument("--run-dir", metavar="DIR", help="run folder (default runs/<config>-<date>-<time>)")
    p.add_argument("--seed", type=int, metavar="S", help="= train.seed")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue RUN_DIR from its latest checkpoint, same config")
    p.add_argument("--rerun", metavar="OUT.rrd", help="record the final evaluation episodes with rerun")
    add_bind_argument(p)
    p.add_argument("overrides", nargs="*", metavar="key=value", help="e.g. ppo.n_steps=256 env.task.time_limit=2.0")
    return p


def _flag_overrides(args) -> dict:
    out = {}
    if args.total_timesteps is not None:
        out["train.total_timesteps"] = args.total_timesteps
    if args.seed is not None:
        out["train.seed"] = args.seed
    return out


def _check_final_eval(rerun, cfg) -> None:
    """A final evaluation on Ray workers must be possible before hours of training go into it."""
    import importlib.util

    from knotenv.config import ConfigError

    if cfg.final_eval.workers == 0 or cfg.final_eval.episodes == 0:
        return
    if rerun is not None:
        raise ConfigError("--rerun records the final evaluation serially; drop it or set final_eval.workers=0")
    if importlib.util.find_spec("ray") is None:
        raise ConfigError(
            f'final_eval.workers={cfg.final_eval.workers} needs Ray: pip install -e ".[ray]" '
            "(or set final_eval.workers=0)"
        )


def join_ray_cluster(cfg) -> None:
    """Join the cluster at ``train.ray_address`` now, not after hours of training, when the run will use it.

    ``local`` always works (it starts Ray on this machine when the run needs it), so only ``auto`` and
    ``HOST:PORT`` are joined here; the runtime stays up for the run. Raises :class:`NoRayCluster`.
    """
    from knotenv.distributed import LOCAL, connect

    uses_ray = cfg.train.vec_env == "ray" or (cfg.final_eval.workers > 0 and cfg.final_eval.episodes > 0)
    if uses_ray and cfg.train.ray_address != LOCAL:
        connect(cfg.train.ray_address)


def prepare(argv: list[str]):
    """Parse and resolve everything; raises ConfigError before any training. Returns (cfg, run_dir, resume, rerun)."""
    from knotenv.config import ConfigError, parse_kv
    from knotenv.training.config import resolve
    from knotenv.training.run_dir import default_run_dir
    from knotenv.viz.serve import set_default_bind

    args = build_parser().parse_args(argv)
    cli = {**_flag_overrides(args), **parse_kv(args.overrides)}
    try:
        set_default_bind(args.rerun_bind)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    if args.rerun is not None and not (args.rerun.endswith(".rrd") or args.rerun in ("spawn", "serve")):
        raise ConfigError(f"--rerun {args.rerun!r}: give a path ending in .rrd (or spawn / serve)")
    if args.rerun is not None and args.rerun.endswith(".rrd"):
        try:  # the recorder does not create folders; find out now, not after training
            Path(args.rerun).resolve().parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ConfigError(f"--rerun {args.rerun!r}: cannot create its folder ({e})") from None
    if args.resume:
        run = Path(args.resume)
        if args.config or args.run_dir:
            raise ConfigError("--resume uses the run's own config.yaml and folder; drop --config / --run-dir")
        bad = sorted(k for k in cli if not k.startswith(RESUME_KEYS))
        if bad:
            raise ConfigError(f"--resume keeps the run's config; {bad} may not change (allowed: {list(RESUME_KEYS)})")
        if not (run / "config.yaml").is_file():
            raise ConfigError(f"--resume {str(run)!r}: no config.yaml there; is it a run folder?")
        cfg = resolve(run / "config.yaml", cli)
        _check_final_eval(args.rerun, cfg)
        return cfg, run, True, args.rerun
    configs = args.config or [str(DEFAULT_CONFIG)]
    cfg = resolve(*configs, cli)
    _check_final_eval(args.rerun, cfg)
    run = Path(args.run_dir) if args.run_dir else default_run_dir(configs[0], ROOT / "runs")
    if (run / "config.yaml").exists():
        raise ConfigError(f"--run-dir {str(run)!r} already holds a run; pick a new folder or use --resume")
    return cfg, run, False, args.rerun


def main(argv: list[str] | None = None) -> int:
    from knotenv.config import ConfigError

    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        cfg, run, resume, rerun = prepare(argv)
        join_ray_cluster(cfg)
    except ConfigError as e:
        return fail("train.py: config error", e)
    except NoRayCluster as e:
        return fail("train.py", e.line("train.ray_address=local"), 1)
    from knotenv.training.trainer import run as train_run

    print(f"run folder: {run}")
    try:
        train_run(cfg, run, resume=resume, rerun=rerun, command=shlex.join(["python", "train.py", *argv]))
    except KeyboardInterrupt:
        return 130
    except ConfigError as e:
        return fail("train.py", e)
    print(f"done: {run}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
