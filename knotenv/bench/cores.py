"""How far two cores scale bare ``mj_step`` on this machine, for :mod:`knotenv.bench`.

The vec-env and training figures divide two envs' throughput by one's. On a VM the two "cores" may share a
host core's execution units or caches with each other or with other tenants, so before reading a low 2-env
ratio as the software's, this probe measures the ceiling: the same bare ``mj_step`` work (a mid-knot state of
the scripted symmetric knot, level 1) in one process, then in two processes started together at a barrier.
``scaling`` = (2 x steps / the slower of the two walls) / (steps / the single wall): 2 is perfect, 1 means the
second core adds nothing. The single and pair windows alternate, so both see the same drift in the host's load.
"""

from __future__ import annotations

import multiprocessing as mp
import time

import mujoco

from knotenv.bench.util import summary

WARM_ENV_STEPS = 60  # scripted env steps before the timed block: the fingers are in the warps by then
SEED, LEVEL = 10000, 1


def _mid_knot_state(fidelity: str):
    import gymnasium as gym

    import knotenv  # noqa: F401  (registers the env ids in a fresh process)
    from knotenv.policies.loading import scripted_policy

    env = gym.make("knotenv/SymmetricKnot-v0", fidelity=fidelity, randomize=LEVEL)
    obs, _ = env.reset(seed=SEED)
    policy = scripted_policy("symmetric", env)
    for _ in range(WARM_ENV_STEPS):
        action, _ = policy.predict(obs, deterministic=True)
        obs, *_ = env.step(action)
    sim = env.unwrapped.sim
    return sim.model, sim.data, sim.frame_skip


def _worker(fidelity: str, env_steps: int, barrier, out) -> None:
    model, data, frame_skip = _mid_knot_state(fidelity)
    start = mujoco.MjData(model)
    mujoco.mj_copyData(start, model, data)
    barrier.wait()
    t0 = time.perf_counter()
    for _ in range(env_steps):
        mujoco.mj_step(model, data, nstep=frame_skip)
    out.put(time.perf_counter() - t0)


def _window(fidelity: str, n_procs: int, env_steps: int, ctx) -> float:
    """Wall seconds of the slowest of ``n_procs`` processes each stepping ``env_steps`` x frame_skip."""
    barrier, out = ctx.Barrier(n_procs), ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(fidelity, env_steps, barrier, out)) for _ in range(n_procs)]
    for p in procs:
        p.start()
    walls = [out.get(timeout=600) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        if p.exitcode != 0:
            raise RuntimeError(f"core-scaling worker exited with {p.exitcode}")
    return max(walls)


def core_scaling(fidelity: str, env_steps: int, windows: int, log=print, start_method: str = "forkserver") -> dict:
    if env_steps < 1 or windows < 1:
        raise ValueError(f"env_steps={env_steps} and windows={windows} must be >= 1")
    ctx = mp.get_context(start_method)
    ratios, single, pair = [], [], []
    for _ in range(windows):
        one = _window(fidelity, 1, env_steps, ctx)
        two = _window(fidelity, 2, env_steps, ctx)
        single.append(env_steps / one)
        pair.append(2 * env_steps / two)
        ratios.append(pair[-1] / single[-1])
    out = {
        "fidelity": fidelity,
        "state": f"scripted symmetric, level {LEVEL}, seed {SEED}, after {WARM_ENV_STEPS} env steps",
        "env_steps_per_window": env_steps,
        "single_env_steps_per_s": summary(single),
        "pair_env_steps_per_s": summary(pair),
        "scaling": summary(ratios),
        "note": "bare mj_step blocks of one env step; 2 = two cores do twice the work of one",
    }
    log(f"  core scaling ({fidelity}, bare mj_step): 2 processes / 1 = {out['scaling']['median']:.2f}")
    return out


__all__ = ["core_scaling"]
