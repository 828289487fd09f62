"""Parallel throughput and memory per env for :mod:`knotenv.bench`.

Throughput: SB3 ``DummyVecEnv(1)``, ``SubprocVecEnv(1)`` and ``SubprocVecEnv(2)``
driven by the scripted symmetric policy (batched, one memory per member; the
vec envs reset themselves after each episode, pull test included), counted as
env steps per wall second over all members.

Memory: a fresh Python process (so nothing else the bench built is counted)
imports the package, then creates one env and runs it, then a second one; the
RSS growth (psutil) over the import baseline is the cost of the first env, the
further growth the marginal cost of another env in the same process.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
import time

import numpy as np

from knotenv.bench.episode import make_env
from knotenv.bench.util import summary
from knotenv.eval.episode import run_episode as play
from knotenv.policies.loading import scripted_policy

MB = 1024.0 * 1024.0
LAYOUTS = (("dummy", 1), ("subproc", 1), ("subproc", 2))


def _vec(kind: str, n: int, fidelity: str, start_method: str):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [functools.partial(make_env, fidelity) for _ in range(n)]
    return DummyVecEnv(fns) if kind == "dummy" else SubprocVecEnv(fns, start_method=start_method)


def vec_throughput(
    kind: str, n: int, fidelity: str, steps: int, windows: int, warmup: int = 5, start_method: str = "forkserver"
) -> dict:
    """Env steps/s (all members together) in ``windows`` windows of ``steps`` vec steps each."""
    t0 = time.perf_counter()
    vec = _vec(kind, n, fidelity, start_method)
    try:
        obs = vec.reset()
        startup = time.perf_counter() - t0
        local = make_env(fidelity)  # the policy reads layouts and ranges from an env of the same config
        policy = scripted_policy("symmetric", local)
        start = np.ones(n, dtype=bool)
        episodes = 0

        def advance(k: int):
            nonlocal obs, start, episodes
            for _ in range(k):
                action, _ = policy.predict(obs, episode_start=start)
                obs, _, dones, _ = vec.step(action)
                start = dones
                episodes += int(dones.sum())

        advance(warmup)
        rates = []
        for _ in range(windows):
            t = time.perf_counter()
            advance(steps)
            rates.append(n * steps / (time.perf_counter() - t))
        local.close()
    finally:
        vec.close()
    return {
        "vec": f"{'DummyVecEnv' if kind == 'dummy' else 'SubprocVecEnv'}({n})",
        "n_envs": n,
        "steps_per_window": steps,
        "startup_s": startup,
        "episodes_ended": episodes,
        "env_steps_per_s": summary(rates),
    }


def parallel(fidelity: str, steps: int, windows: int, log=print) -> dict:
    out = {"fidelity": fidelity, "policy": "scripted symmetric", "layouts": {}}
    for kind, n in LAYOUTS:
        r = vec_throughput(kind, n, fidelity, steps, windows)
        out["layouts"][f"{kind}_{n}"] = r
        log(
            f"  {r['vec']} ({fidelity}): {r['env_steps_per_s']['median']:.1f} env steps/s total "
            f"(startup {r['startup_s']:.1f} s)"
        )
    lay = out["layouts"]
    two = lay["subproc_2"]["env_steps_per_s"]["median"]
    out["ratio_2env_vs_1env"] = two / lay["dummy_1"]["env_steps_per_s"]["median"]
    out["ratio_2env_vs_subproc_1env"] = two / lay["subproc_1"]["env_steps_per_s"]["median"]
    return out


# ---------------------------------------------------------------------- memory
def _rss() -> float:
    import psutil

    return psutil.Process().memory_info().rss / MB


class _PeakRss:
    """Episode hook: the peak resident set size, sampled every ``every`` env steps."""

    def __init__(self, start: float, every: int = 5):
        self.peak, self.every, self.n = start, every, 0

    def on_reset(self, env, obs, info, policy):
        self.peak = max(self.peak, _rss())

    def on_step(self, env, obs, action, reward, info, policy):
        if self.n % self.every == 0:
            self.peak = max(self.peak, _rss())
        self.n += 1


def child(fidelity: str, steps: int) -> dict:
    """Runs in a fresh process: RSS growth of a first and a second env, each created and run ``steps`` steps."""
    import gc

    import gymnasium  # noqa: F401

    gc.collect()
    base = _rss()
    out = {"baseline_mb": base}
    level = base
    keep = []  # the first env stays alive while the second is measured
    for name in ("first_env", "second_env"):
        env = make_env(fidelity)
        created = _rss()
        policy = scripted_policy("symmetric", env)
        probe = _PeakRss(created)
        done, seed = 0, 0
        while done < steps:  # whole episodes (and a last partial one) through the harness's loop
            ep = play(env, policy, seed=seed, hooks=[probe], max_steps=steps - done)
            done, seed = done + ep.steps, None
        peak = probe.peak
        peak = max(peak, _rss())
        out[f"{name}_created_mb"] = created - level
        out[f"{name}_peak_mb"] = peak - level
        level = peak
        keep.append(env)
    for env in keep:
        env.close()
    return out


def memory(fidelity: str, steps: int, runs: int, log=print) -> dict:
    code = (
        "import json, sys; from knotenv.bench.parallel import child; "
        f"print(json.dumps(child({fidelity!r}, {int(steps)})))"
    )
    res = []
    for _ in range(runs):
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
        if p.returncode != 0:
            raise RuntimeError(f"memory probe failed (rc {p.returncode}): {p.stderr[-2000:]}")
        res.append(json.loads(p.stdout.strip().splitlines()[-1]))
    out = {
        "fidelity": fidelity,
        "steps": steps,
        "method": "psutil RSS growth in a fresh process",
        "baseline_mb": summary([r["baseline_mb"] for r in res]),
    }
    for k in ("first_env_created_mb", "first_env_peak_mb", "second_env_created_mb", "second_env_peak_mb"):
        out[k] = summary([r[k] for r in res])
    log(
        f"  memory ({fidelity}): first env {out['first_env_peak_mb']['median']:.1f} MB, "
        f"another env {out['second_env_peak_mb']['median']:.1f} MB"
    )
    return out
