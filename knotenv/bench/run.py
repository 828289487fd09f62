"""Benchmark: ``python -m knotenv.bench [--quick] [--json OUT] [--runs N]``.

Measures, on this machine, the raw physics rate of the knot scene, the env's
overhead on top of it, the real-time factor and verified knots per core-hour of
the scripted symmetric knot at both fidelities, vec-env throughput with 1 and 2
envs, how far two cores scale bare ``mj_step`` (:mod:`knotenv.bench.cores`), the
main job's training throughput with 1 and 2 envs, memory per env,
how ``mj_step`` cost grows with yarn segments and warps,
and where the time inside ``mj_step`` goes, and what pixel observations cost
(:mod:`knotenv.bench.pixels`). Every figure is the median of
several runs with min and max. ``docs/reference/results-schema.md`` explains each figure.

``--quick`` (< ~60 s) does one short run of each; the full run does ≥ 5 and
takes a few minutes. The cores are shared, so the load average is recorded.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import time
from pathlib import Path

from knotenv.bench import cores as bench_cores
from knotenv.bench import episode as bench_episode
from knotenv.bench import interleave as bench_interleave
from knotenv.bench import parallel as bench_parallel
from knotenv.bench import pixels as bench_pixels
from knotenv.bench import sweep as bench_sweep
from knotenv.bench import training as bench_training
from knotenv.bench.table import print_tables
from knotenv.bench.util import command_line, loadavg, summary, write_json_atomic
from knotenv.config import FIDELITIES, make_config
from knotenv.machine import machine_info

MODES = {
    "quick": dict(
        runs=1,
        vec_fidelities=("fast",),
        vec_steps=100,
        vec_windows=1,
        core_steps=50,
        mem_fidelities=("fast",),
        mem_steps=20,
        sweep_fidelity="fast",
        segments=(16, 24),
        warps=(2, 6),
        sweep_steps=200,
        pixel_steps=100,
        lever_seeds=(10000,),
        train_n_steps=256,
        train_rollouts=2,  # the async rollouts of the main job start with the second
    ),
    "full": dict(
        runs=5,
        vec_fidelities=("fast", "standard"),
        vec_steps=200,
        vec_windows=5,
        core_steps=200,
        mem_fidelities=("fast", "standard"),
        mem_steps=30,
        sweep_fidelity="standard",
        segments=(16, 24, 32, 48, 64),
        warps=(2, 4, 6, 10),
        sweep_steps=500,
        pixel_steps=300,
        lever_seeds=(10000, 10001, 10002, 10003),
        train_n_steps=None,  # the main job's own 1024 per sub-env
        train_rollouts=3,
    ),
}
# per-run figures of an episode run that get a median/min/max summary
EPISODE_FIGURES = (
    "physics_steps_per_s",
    "physics_steps_per_cpu_s",
    "env_steps_per_s",
    "env_overhead",
    "env_overhead_cpu",
    "rtf",
    "rtf_cpu",
    "knots_per_core_hour",
    "knots_per_cpu_hour",
    "python_share",
    "episode_wall_s",
    "physics_wall_s",
    "env_wall_s",
    "episode_cpu_s",
)


def _episodes_block(fidelity: str, runs: list[dict]) -> dict:
    cfg = make_config(None, fidelity)
    per_run = [{k: v for k, v in r.items() if k != "timers"} for r in runs]
    return {
        "timestep": cfg.sim.timestep,
        "frame_skip": cfg.sim.frame_skip,
        "control_dt": cfg.sim.timestep * cfg.sim.frame_skip,
        "successes": sum(r["success"] for r in runs),
        "episodes": len(runs),
        "figures": {k: summary([r[k] for r in runs]) for k in EPISODE_FIGURES},
        "runs": per_run,
    }


def _knots_block(runs: list[dict]) -> dict:
    wall = sum(r["episode_wall_s"] for r in runs)
    ok = sum(r["success"] for r in runs)
    return {
        **summary([r["knots_per_core_hour"] for r in runs]),
        "pooled": 3600.0 * ok / wall,
        "successes": ok,
        "episodes": len(runs),
        "wall_s": wall,
        "note": "verified (pull-tested) knots per wall hour of one core, scripted symmetric policy",
    }


def _profile_block(runs: list[dict]) -> dict:
    total = sum(r["timers"] for r in runs)
    shares = bench_episode.profile_shares(total)
    py = summary([r["python_share"] for r in runs])
    phys = 1.0 - py["median"]
    return {
        **shares,
        "python_share": py,
        "of_env_step": {
            "collision": shares["collision_share"] * phys,
            "constraint": shares["constraint_share"] * phys,
            "rest_of_mj_step": shares["rest_share"] * phys,
            "python": py["median"],
        },
        "source": "MuJoCo data.timer around the shadow mj_step loops (seconds, summed over runs); python_share: "
        "(env.step wall - MuJoCo STEP timer of the env's own mj_step calls) / env.step wall",
    }


def run(quick: bool = False, runs: int | None = None, log=print, argv: list[str] | None = None) -> dict:
    """Run the benchmark and return the JSON-ready result dict."""
    import torch

    torch.set_num_threads(1)
    mode = "quick" if quick else "full"
    p = dict(MODES[mode])
    if runs is not None:
        if runs < 1:
            raise ValueError(f"runs={runs} must be >= 1")
        p["runs"] = p["vec_windows"] = runs
    t0 = time.perf_counter()
    load: dict = {"start": loadavg()}
    res: dict = {
        "schema": "knotenv.bench/1",
        "mode": mode,
        "command": command_line(argv),
        "started_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "params": p,
        "load": load,
    }

    episodes, knots, profile = {}, {}, {}
    for fid in FIDELITIES:
        load[f"episodes_{fid}"] = loadavg()
        log(f"scripted episodes ({fid}, {p['runs']} run(s))")
        rr = bench_episode.bench_fidelity(fid, p["runs"], log)["runs"]
        episodes[fid] = _episodes_block(fid, rr)
        knots[fid] = _knots_block(rr)
        profile[fid] = _profile_block(rr)
    res.update(episodes=episodes, knots_per_core_hour=knots, profile=profile)

    res["levers"] = {}
    for fid in FIDELITIES:
        load[f"levers_{fid}"] = loadavg()
        log(f"defaults vs speed levers on, interleaved, level 1 ({fid}, seeds {list(p['lever_seeds'])})")
        levers = bench_interleave.LEVERS[fid]
        res["levers"][fid] = bench_interleave.interleaved({}, levers, fid, p["lever_seeds"], level=1)

    load["fast_model"] = loadavg()
    log(f"the fast model before #12's second round vs now, interleaved, level 1 (seeds {list(p['lever_seeds'])})")
    old_fast = bench_interleave.FAST_BEFORE
    res["fast_model"] = bench_interleave.interleaved(old_fast, {}, "fast", p["lever_seeds"], level=1)

    load["standard_model"] = loadavg()
    log(
        "the earlier standard model (24 uniform ball-joint yarn segments, 0.2 ms step) vs now, interleaved, level 1 "
        f"(seeds {list(p['lever_seeds'])})"
    )
    old_std = bench_interleave.STANDARD_BEFORE
    res["standard_model"] = bench_interleave.interleaved(old_std, {}, "standard", p["lever_seeds"], level=1)

    res["parallel"] = {}
    for fid in p["vec_fidelities"]:
        load[f"parallel_{fid}"] = loadavg()
        log(f"vec-env throughput ({fid})")
        res["parallel"][fid] = bench_parallel.parallel(fid, p["vec_steps"], max(p["vec_windows"], 1), log)

    load["core_scaling"] = loadavg()
    log("core scaling: bare mj_step in 2 processes vs 1 (fast)")
    res["core_scaling"] = bench_cores.core_scaling("fast", p["core_steps"], max(p["vec_windows"], 1), log)

    load["training"] = loadavg()
    res["training"] = bench_training.training_throughput((1, 2), p["train_rollouts"], p["train_n_steps"], log=log)

    res["memory"] = {}
    for fid in p["mem_fidelities"]:
        load[f"memory_{fid}"] = loadavg()
        res["memory"][fid] = bench_parallel.memory(fid, p["mem_steps"], p["runs"], log)

    load["cost_growth"] = loadavg()
    log(f"cost growth ({p['sweep_fidelity']})")
    res["cost_growth"] = bench_sweep.cost_growth(
        p["sweep_fidelity"], p["segments"], p["warps"], p["sweep_steps"], p["runs"], log=log
    )
    load["pixels"] = loadavg()
    log("pixel observations (fast): state, 1x84, 2x84 cameras")
    res["pixels"] = bench_pixels.safe_pixel_cost("fast", p["pixel_steps"], p["runs"], log=log)
    load["end"] = loadavg()

    std, fast = episodes["standard"]["figures"], episodes["fast"]["figures"]
    vec = res["parallel"].get("fast") or next(iter(res["parallel"].values()))
    mem = res["memory"].get("standard") or res["memory"]["fast"]
    res.update(
        rtf_standard=std["rtf"]["median"],
        rtf_fast=fast["rtf"]["median"],
        env_overhead=std["env_overhead"]["median"],
        physics_steps_per_s=std["physics_steps_per_s"]["median"],
        env_steps_per_s=std["env_steps_per_s"]["median"],
        physics_steps_per_s_fast=fast["physics_steps_per_s"]["median"],
        env_overhead_fast=fast["env_overhead"]["median"],
        knots_per_core_hour_standard=knots["standard"]["median"],
        knots_per_core_hour_fast=knots["fast"]["median"],
        knots_per_cpu_hour_L1_standard=res["levers"]["standard"]["old_knots_per_cpu_hour"],
        knots_per_cpu_hour_L1_fast=res["levers"]["fast"]["old_knots_per_cpu_hour"],
        speedup_levers_standard=res["levers"]["standard"]["speedup"],
        speedup_levers_fast=res["levers"]["fast"]["speedup"],
        speedup_fast_model=res["fast_model"]["speedup"],
        speedup_standard_model=res["standard_model"]["speedup"],
        parallel_ratio_2env=vec["ratio_2env_vs_1env"],
        core_scaling_2proc=res["core_scaling"]["scaling"]["median"],
        training_steps_per_s_1env=res["training"]["layouts"]["1_envs"]["env_steps_per_s"],
        training_steps_per_s_2env=res["training"]["layouts"]["2_envs"]["env_steps_per_s"],
        training_async_vs_lockstep=res["training"].get("ratio_async_vs_lockstep"),
        memory_per_env_mb=mem["first_env_peak_mb"]["median"],
        pixels_extra_step_time_1x84=res["pixels"].get("extra_1x84"),
        duration_s=time.perf_counter() - t0,
    )
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m knotenv.bench", description=__doc__.split("\n\n")[1])
    ap.add_argument("--quick", action="store_true", help="one short run of each figure (< ~60 s)")
    ap.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="OUT",
        help="where to write the JSON (default runs/bench/bench_<mode>.json)",
    )
    ap.add_argument("--runs", type=int, default=None, help="runs per figure (default: quick 1, full 5)")
    args = ap.parse_args(argv)
    if args.runs is not None and args.runs < 1:
        ap.error(f"--runs={args.runs} must be >= 1")
    res = run(quick=args.quick, runs=args.runs, argv=argv)
    out = args.json or Path("runs/bench") / f"bench_{res['mode']}.json"
    print_tables(res)
    print("\n".join(bench_pixels.format_lines(res["pixels"])))
    write_json_atomic(out, res)
    print(f"wrote {out} ({res['duration_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
