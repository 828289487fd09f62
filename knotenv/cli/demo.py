"""One scripted knot episode, optionally recorded to Rerun.

    python -m knotenv.cli.demo                              # symmetric knot, prints the outcome
    python -m knotenv.cli.demo --rerun knot.rrd             # ... and records it (open: rerun knot.rrd)
    python -m knotenv.cli.demo --env knotenv/AsymmetricKnot-v0 --rerun serve   # headless: attach a viewer

The scripted policy matches the env's target knot (symmetric or asymmetric).
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium as gym

import knotenv  # noqa: F401 - registers the env ids
from knotenv.config import FIDELITIES, ConfigError
from knotenv.envs.randomize import LEVELS
from knotenv.eval.episode import run_episode
from knotenv.knots import catalog
from knotenv.policies.loading import scripted_policy
from knotenv.viz.serve import add_bind_argument, set_default_bind


def make_policy(env):
    """The scripted plan of the env's knot (from the catalog)."""
    return scripted_policy(env.unwrapped.knot.name, env)


def play(env, policy, seed: int | None = None, recorder=None) -> tuple[dict, int, float]:
    """One episode through the harness's loop; returns (final info, steps, wall seconds)."""
    ep = run_episode(env, policy, seed=seed, hooks=[recorder] if recorder is not None else [])
    return ep.info, ep.steps, ep.wall_time


def format_outcome(info: dict, steps: int, wall: float) -> str:
    kt = info.get("knot_time")
    return (
        f"class={info['knot_class']} holds={info['knot_holds']} "
        f"knot_time={'-' if kt is None else f'{kt:.3f} s'} success={info['is_success']} "
        f"failure={info.get('failure_reason')} wraps=({info['wraps'][0]:+.2f}, {info['wraps'][1]:+.2f}) "
        f"steps={steps} sim_time={info['sim_time']:.3f} s wall={wall:.2f} s"
    )


def bench(env_id: str, seed: int, fidelity: str, n: int) -> int:
    """Median wall time of ``n`` scripted episodes without and ``n`` with an ``EpisodeRecorder`` to a file."""
    import os
    import statistics
    import tempfile

    from knotenv.viz import EpisodeRecorder

    env = gym.make(env_id, fidelity=fidelity)
    policy = make_policy(env)
    play(env, policy, seed=seed)  # warm-up (imports, first compile)
    times: dict[str, list[float]] = {"plain": [], "recorded": []}
    cpu: dict[str, list[float]] = {"plain": [], "recorded": []}
    steps = {}
    with tempfile.TemporaryDirectory() as d:
        for i in range(n):
            for mode in ("plain", "recorded"):
                t0, c0 = time.perf_counter(), time.process_time()
                rec = EpisodeRecorder(os.path.join(d, f"b{i}.rrd"), "bench") if mode == "recorded" else None
                info, steps[mode], _ = play(env, policy, seed=seed, recorder=rec)
                if rec is not None:
                    rec.close()  # included: flushing and writing the file are part of the cost
                times[mode].append(time.perf_counter() - t0)
                cpu[mode].append(time.process_time() - c0)  # all threads: includes Rerun's writer threads
        size = os.path.getsize(os.path.join(d, "b0.rrd"))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{env_id} fidelity={fidelity} seed={seed}: {steps['plain']} steps per episode, {n} episodes each")
    mcpu = {k: statistics.median(v) for k, v in cpu.items()}
    for k, v in times.items():
        print(f"  {k:9s} wall median {med[k]:.3f} s (all: {', '.join(f'{x:.3f}' for x in v)}); CPU {mcpu[k]:.3f} s")
    print(
        f"  ratio recorded/plain: wall {med['recorded'] / med['plain']:.3f}, "
        f"CPU {mcpu['recorded'] / mcpu['plain']:.3f}; "
        f"{(med['recorded'] - med['plain']) / steps['plain'] * 1e3:.2f} ms wall per step; .rrd {size / 1e6:.2f} MB"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m knotenv.cli.demo", description=__doc__.split("\n\n")[0])
    envs = [k.env_id for k in catalog.specs()]
    p.add_argument("--env", default=envs[0], choices=envs, help="env id (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fidelity", default="standard", choices=FIDELITIES)
    p.add_argument("--randomize", type=int, default=0, choices=sorted(LEVELS))
    p.add_argument(
        "--rerun",
        metavar="TARGET",
        default=None,
        help="record to a .rrd file, 'spawn' a viewer or 'serve' over gRPC (headless)",
    )
    add_bind_argument(p)
    p.add_argument(
        "--images-every",
        type=int,
        default=None,
        metavar="N",
        help="with --rerun: also log the closeup camera every N steps (slow on CPU)",
    )
    p.add_argument(
        "--bench",
        type=int,
        default=0,
        metavar="N",
        help="time N episodes without and N with recording to a temporary .rrd (alternating); "
        "prints the median wall times and their ratio",
    )
    args = p.parse_args(argv)
    if args.bench:
        return bench(args.env, args.seed, args.fidelity, args.bench)
    if args.images_every is not None and not args.rerun:
        p.error("--images-every needs --rerun")
    try:
        set_default_bind(args.rerun_bind)
    except ValueError as e:
        p.error(str(e))
    try:
        env = gym.make(args.env, fidelity=args.fidelity, randomize=args.randomize)
    except ConfigError as e:
        p.error(str(e))
    recorder = None
    if args.rerun:
        from knotenv.viz import EpisodeRecorder

        try:
            recorder = EpisodeRecorder(
                args.rerun, f"demo-{args.env.split('/')[-1]}-seed{args.seed}", images_every=args.images_every
            )
        except (ValueError, RuntimeError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    policy = make_policy(env)
    try:
        info, steps, wall = play(env, policy, seed=args.seed, recorder=recorder)
        print(f"{args.env} seed={args.seed} fidelity={args.fidelity}: {format_outcome(info, steps, wall)}", flush=True)
    finally:
        if recorder is not None:
            recorder.close()
            if args.rerun.endswith(".rrd"):
                print(f"recorded to {args.rerun}; open it with: rerun {args.rerun}")
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
