"""What Ray costs and gives on this machine, measured in one run (figures for docs/explanation/scaling.md).

    python -m knotenv.bench.ray_scaling --episodes 8 --repeats 3 --steps 6144 --json docs/results/ray_bench.json

1. Evaluation: the scripted symmetric knot, ``--episodes`` full episodes at randomize 2 and fast
   fidelity, serially, then on 1 and 2 Ray workers (same seeds; the per-episode results are checked to
   be the serial ones), ``--repeats`` times in turn. Ratios (medians over the rounds): Ray wall time
   over serial (end to end, and without the one-off actor start-up), episodes per hour of 2 workers
   over 1.
2. Training: residual PPO (``configs/ppo_residual_async.yaml``, 2 sub-envs, fast, randomize 2, no periodic or
   final eval) for ``--steps`` env steps with ``vec_env=dummy`` and ``vec_env=ray`` (1 env per actor), both in
   SB3's lockstep rollouts, and ``vec_env=ray`` with ``train.rollout=async`` (each actor plays its sub-env's
   rollout column, the main job's mode); ratios of SB3's env steps per wall second. Also raw stepping (random
   actions, no learning) of DummyVecEnv(2) and RayVecEnv(2) in 1 and 2 actors.
3. Bytes per env step between driver and actors: the pickled action slice sent and the pickled
   (obs, reward, done, info) returned, per env.

The load average is recorded before and after each measurement: on a shared machine the wall-time
ratios are only as good as the cores were free. CPU seconds (driver plus Ray workers) per episode or
per env step are reported too: they do not depend on how the scheduler shares the cores out.
"""

from __future__ import annotations

import io
import os
import pickle
import time

import numpy as np

ENV = "knotenv/SymmetricKnot-v0"


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _strip(recs):
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in recs]


def _eval_round(episodes: int, randomize: int, fidelity: str) -> dict:
    """Serial, then 1 and 2 Ray workers, on the same seeds; wall and CPU times and the ratios."""
    from rich.console import Console

    from knotenv.distributed.ray_eval import run_policies
    from knotenv.eval.harness import evaluate

    kw = {"episodes": episodes, "seed": 0, "randomize": randomize, "fidelity": fidelity}
    out: dict = {}
    load0 = _load()
    t0, c0 = time.perf_counter(), time.process_time()
    rep = evaluate(["scripted-symmetric"], ENV, progress=False, console=Console(file=io.StringIO()), **kw)
    serial_s, serial_cpu = time.perf_counter() - t0, time.process_time() - c0
    serial = rep["policies"]["scripted-symmetric"]
    out["serial"] = {"wall_s": serial_s, "cpu_s": serial_cpu, "load_before": load0, "load_after": _load()}
    for w in (1, 2):
        load0 = _load()
        t0, c0 = time.perf_counter(), time.process_time()
        res, info = run_policies(["scripted-symmetric"], ENV, config=None, workers=w, progress=False, **kw)
        wall, driver_cpu = time.perf_counter() - t0, time.process_time() - c0
        same = _strip(res["scripted-symmetric"]["per_episode"]) == _strip(serial["per_episode"])
        out[f"ray_{w}"] = {
            "wall_s": wall,
            "startup_s": info["startup_s"],
            "episodes_wall_s": wall - info["startup_s"],
            "identical_to_serial": same,
            "driver_cpu_s": driver_cpu,
            "workers_cpu_s": info["worker_cpu_s"],
            "load_before": load0,
            "load_after": _load(),
        }
    r1, r2 = out["ray_1"], out["ray_2"]
    out["ratios"] = {
        "ray1_over_serial_end_to_end": r1["wall_s"] / serial_s,
        "ray1_over_serial_without_startup": r1["episodes_wall_s"] / serial_s,
        "ray1_over_serial_cpu": (r1["driver_cpu_s"] + r1["workers_cpu_s"]) / serial_cpu,
        "episodes_per_hour_2_over_1_workers": r1["episodes_wall_s"] / r2["episodes_wall_s"],
        "episodes_per_hour_2_over_1_end_to_end": r1["wall_s"] / r2["wall_s"],
    }
    out["successes"] = serial["successes"]
    return out


def bench_eval(episodes: int, randomize: int, fidelity: str, repeats: int = 1) -> dict:
    """``repeats`` interleaved rounds of :func:`_eval_round`; the ratios are the rounds' medians.

    One serial run followed by one Ray run compares two stretches of time on a shared VM, whose speed
    drifts by 10 % or more between minutes; interleaving the runs and taking the median of the per-round
    ratios keeps that drift out of the ratio.
    """
    rounds = [_eval_round(episodes, randomize, fidelity) for _ in range(repeats)]
    out: dict = {"episodes": episodes, "randomize": randomize, "fidelity": fidelity, "repeats": repeats}
    out.update({k: rounds[0][k] for k in ("serial", "ray_1", "ray_2", "successes")})
    out["rounds"] = rounds
    out["ratios"] = {k: float(np.median([r["ratios"][k] for r in rounds])) for k in rounds[0]["ratios"]}
    out["ratios_per_round"] = {k: [r["ratios"][k] for r in rounds] for k in rounds[0]["ratios"]}
    out["identical_to_serial"] = all(r[f"ray_{w}"]["identical_to_serial"] for r in rounds for w in (1, 2))
    return out


def _cfg(vec: str, steps: int, envs_per_actor: int = 0, rollout: str = "lockstep"):
    from knotenv.training.config import resolve

    over = {
        "train.total_timesteps": steps,
        "train.n_envs": 2,
        "train.randomize": 2,
        "train.vec_env": vec,
        "train.progress_bar": False,
        "train.verbose": 0,
        "eval.freq": 0,
        "checkpoint.freq": 0,
        "final_eval.episodes": 0,
        "train.rollout": rollout,  # lockstep: the vec envs on the same footing (a DummyVecEnv cannot run async)
    }
    if vec == "ray":
        over["train.ray_envs_per_actor"] = envs_per_actor or 1
    from pathlib import Path

    return resolve(Path(__file__).resolve().parents[2] / "configs" / "ppo_residual_async.yaml", over)


def bench_train(steps: int, tmp: str) -> dict:
    from pathlib import Path

    from knotenv.training.trainer import train_model

    out: dict = {"steps": steps, "n_envs": 2, "config": "configs/ppo_residual_async.yaml, randomize 2, fast"}
    for vec, rollout in (("dummy", "lockstep"), ("ray", "lockstep"), ("ray", "async")):
        key = vec if rollout == "lockstep" else f"{vec}_{rollout}"
        load0 = _load()
        _, seg = train_model(_cfg(vec, steps, rollout=rollout), Path(tmp) / key)
        out[key] = {
            "steps_per_s": seg["steps_per_s"],
            "wall_s": seg["wall_s"],
            "load_before": load0,
            "load_after": _load(),
        }
    out["ray_over_dummy"] = out["ray"]["steps_per_s"] / out["dummy"]["steps_per_s"]
    # the main job's mode: each actor plays its sub-env's rollout column (train.rollout=async)
    out["ray_async_over_dummy"] = out["ray_async"]["steps_per_s"] / out["dummy"]["steps_per_s"]
    return out


def _actor_cpu(venv) -> float:
    import ray

    actors = getattr(venv, "actors", [])
    return sum(ray.get([a.cpu_s.remote() for a in actors])) if actors else 0.0


def bench_stepping(steps: int) -> dict:
    from knotenv.training.envs import make_vec_env

    out: dict = {"steps_per_env": steps}
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(steps, 2, 12)).astype(np.float32)
    for name, vec, per in (("dummy", "dummy", 0), ("ray_1_actor", "ray", 2), ("ray_2_actors", "ray", 1)):
        cfg = _cfg(vec, 1024, per)
        venv = make_vec_env(cfg, 2, "fast", 2, seed=0, vec_env=vec)
        try:
            venv.reset()
            load0 = _load()
            t0, c0, a0 = time.perf_counter(), time.process_time(), _actor_cpu(venv)
            for a in acts:
                venv.step(a)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0 + _actor_cpu(venv) - a0
        finally:
            venv.close()
        out[name] = {
            "env_steps_per_s": 2 * steps / wall,
            "cpu_s_per_env_step": cpu / (2 * steps),
            "load_before": load0,
            "load_after": _load(),
        }
    out["ray_1_actor_over_dummy"] = out["ray_1_actor"]["env_steps_per_s"] / out["dummy"]["env_steps_per_s"]
    out["ray_2_actors_over_dummy"] = out["ray_2_actors"]["env_steps_per_s"] / out["dummy"]["env_steps_per_s"]
    d = out["dummy"]["cpu_s_per_env_step"]
    out["cpu_per_step_ray_1_actor_over_dummy"] = out["ray_1_actor"]["cpu_s_per_env_step"] / d
    out["cpu_per_step_ray_2_actors_over_dummy"] = out["ray_2_actors"]["cpu_s_per_env_step"] / d
    return out


def bytes_per_step() -> dict:
    """Pickled sizes of what crosses the wire per env step (Ray pickles small arguments inline)."""
    from knotenv.distributed.ray_vec_env import EnvGroup
    from knotenv.training.envs import _thunk

    cfg = _cfg("ray", 1024, 1)
    fn = _thunk(cfg, "fast", 2)
    group = EnvGroup([fn])
    group.venv.seed(0)
    group.reset([0], [{}])
    sizes_out, sizes_in = [], []
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = rng.uniform(-1, 1, size=(1, 12)).astype(np.float32)
        ret = group.step(a)
        sizes_out.append(len(pickle.dumps(a, protocol=5)))
        sizes_in.append(len(pickle.dumps(ret, protocol=5)))
    obs = ret[0]
    group.close()
    import cloudpickle

    return {
        "obs_shape": list(obs.shape[1:]),
        "obs_dtype": str(obs.dtype),
        "obs_raw_bytes": int(obs[0].nbytes),
        "action_raw_bytes": 12 * 4,
        "action_pickled_bytes": int(np.median(sizes_out)),
        "step_return_pickled_bytes_median": int(np.median(sizes_in)),
        "step_return_pickled_bytes_max": int(max(sizes_in)),  # an episode end carries terminal_observation
        "env_factory_pickled_bytes_once": len(cloudpickle.dumps(fn)),
    }


def main(argv=None) -> int:
    from knotenv.cli.common import add_ray_argument, fail, make_parser

    p = make_parser("python -m knotenv.bench.ray_scaling", __doc__)
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--repeats", type=int, default=3, help="interleaved serial / 1 / 2 worker rounds (median ratios)")
    p.add_argument("--steps", type=int, default=2048, help="training env steps per vec env kind")
    p.add_argument("--step-steps", type=int, default=300, help="raw stepping: steps per env")
    p.add_argument("--json", metavar="OUT")
    add_ray_argument(p, "the Ray runtime to measure (default: one started on this machine)")
    args = p.parse_args(argv)
    import tempfile

    from knotenv.atomic import write_json_atomic
    from knotenv.distributed import LOCAL, NoRayCluster, connect
    from knotenv.machine import machine_info

    t0 = time.perf_counter()
    try:
        ray = connect(args.ray or LOCAL)
    except NoRayCluster as e:
        return fail("ray_scaling: error", e.line("`--ray` alone"), 1)
    report = {
        "command": "python -m knotenv.bench.ray_scaling " + " ".join(argv or __import__("sys").argv[1:]),
        "machine": machine_info(),
        "ray": ray.__version__,
        "ray_init_s": time.perf_counter() - t0,
        "cluster_cpus": ray.cluster_resources().get("CPU"),
    }
    report["bytes_per_step"] = bytes_per_step()
    report["eval"] = bench_eval(args.episodes, 2, "fast", args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        report["train"] = bench_train(args.steps, tmp)
    report["stepping"] = bench_stepping(args.step_steps)
    ray.shutdown()
    import json

    print(json.dumps(report, indent=2, default=float))
    if args.json:
        write_json_atomic(args.json, report, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
