"""Scripted-episode measurements for :mod:`knotenv.bench`.

One *run* plays one scripted symmetric knot episode through the env, timing
reset, policy and ``env.step`` separately. Right before each physics block
(every ``Simulator.step`` call, the pull test's included) the block is replayed
from the exact same state with bare ``mujoco.mj_step`` on a shadow ``MjData``:
the same simulated time and the same contacts as the episode (the replay is
checked bit-exact), so ``env wall / bare wall - 1`` is the env's own overhead.
MuJoCo's built-in timers (``data.timer``) on the shadow say where the physics
time goes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.eval.episode import run_episode as play
from knotenv.policies.loading import scripted_policy

ENV_ID = "knotenv/SymmetricKnot-v0"
TIMERS = tuple(mujoco.mjTIMERSTRING)  # index == mjtTimer value
_STEP = TIMERS.index("step")


def make_env(fidelity: str, config=None):
    return gym.make(ENV_ID, fidelity=fidelity, config=config)


def scripted_states(fidelity: str, seed: int, level: int, after):
    """Play the scripted symmetric episode; yield ``(n, sim)`` once ``n`` env steps are done, for each ``n`` of
    ``after`` (increasing). Raises RuntimeError when the episode ends before the last."""
    from knotenv.policies.loading import load_policy

    env = gym.make(ENV_ID, randomize=level, fidelity=fidelity)
    try:
        policy = load_policy("scripted-symmetric", env)
        obs, _ = env.reset(seed=seed)
        for n in range(max(after) + 1):
            if n in after:
                yield n, env.unwrapped.sim
            if n == max(after):
                return
            a, _ = policy.predict(obs)
            obs, _, te, tr, _ = env.step(a)
            if te or tr:
                raise RuntimeError(f"the scripted episode ended at step {n}, before the states were taken")
    finally:
        env.close()


def read_timers(data) -> np.ndarray:
    """Accumulated seconds of every MuJoCo timer (MuJoCo 4 times itself; no callback needed)."""
    return np.array([data.timer[i].duration for i in range(len(TIMERS))])


@dataclass
class Episode:
    sim_time: float
    env_steps: int
    physics_steps: int
    success: bool
    failure_reason: str | None
    reset_wall: float
    policy_wall: float
    env_wall: float  # sum of env.step wall time, the instrument's own time removed
    mj_step_timer: float  # MuJoCo's STEP timer over the episode's own mj_step calls
    physics_wall: float  # bare mj_step loops over the same blocks, on a shadow MjData
    physics_cpu: float  # their thread CPU time (insensitive to other processes on the shared cores)
    env_cpu: float  # thread CPU time of the env.step calls, the instrument's removed
    policy_cpu: float
    physics_timers: np.ndarray  # MuJoCo timers of those bare loops
    max_qpos_deviation: float  # shadow vs episode at each block start (0: exact replay)
    load: dict  # mean solver iterations (max over islands), contacts, constraint rows, islands at block ends

    @property
    def wall(self) -> float:
        return self.reset_wall + self.policy_wall + self.env_wall

    @property
    def cpu(self) -> float:
        """Thread CPU time of policy + env (reset, ~ms, not included)."""
        return self.policy_cpu + self.env_cpu


class _Shadow:
    """Replays each physics block with bare ``mj_step`` on a second MjData, right before the env runs it.

    Interleaving the raw timing with the episode block by block means both see the same machine
    load (the cores are shared), which a separate replay pass afterwards would not.
    """

    def __init__(self, sim):
        self.sim = sim
        self.data = mujoco.MjData(sim.model)
        self.size = mujoco.mj_stateSize(sim.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.state = np.empty(self.size)
        self.wall = self.cpu = self.instrument = self.instrument_cpu = self.dev = 0.0
        self.steps = 0
        self.timers = np.zeros(len(TIMERS))
        self.started = False
        self.samples: list[tuple[int, int, int, int]] = []  # (solver iters, ncon, nefc, nisland) at block ends
        self.pending: int | None = None  # steps of the Simulator.step call in progress

    def block(self, n: int):
        c0, t0 = time.thread_time(), time.perf_counter()
        m, d, d2 = self.sim.model, self.sim.data, self.data
        if self.started:
            self.dev = max(self.dev, float(np.max(np.abs(d2.qpos - d.qpos))))
        mujoco.mj_getState(m, d, self.state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_setState(m, d2, self.state, mujoco.mjtState.mjSTATE_INTEGRATION)
        tm = read_timers(d2)
        c, t = time.thread_time(), time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d2)
        self.wall += time.perf_counter() - t
        self.cpu += time.thread_time() - c
        self.timers += read_timers(d2) - tm
        ni = int(d2.nisland)
        self.samples.append((int(d2.solver_niter[: max(ni, 1)].max()), int(d2.ncon), int(d2.nefc), ni))
        self.started = True
        self.steps += n
        self.instrument += time.perf_counter() - t0
        self.instrument_cpu += time.thread_time() - c0


class _ShadowHook:
    """Episode hook: shadows every physics block of the episode (pull test included) with bare ``mj_step``."""

    def on_reset(self, env, obs, info, policy):
        sim = self.sim = env.unwrapped.sim
        sh = self.shadow = _Shadow(sim)
        orig_step, orig_grasps = sim.step, sim.update_grasps

        def recording_step(n=None):
            sh.pending = sim.frame_skip if n is None else n
            try:
                return orig_step(n)
            finally:
                sh.pending = None

        def recording_grasps():
            orig_grasps()
            if sh.pending:  # mj_step starts from here: after the grasp logic, on the same kinematics
                sh.block(sh.pending)

        # instance attributes, so the pull test's sim.step calls are shadowed too
        sim.step, sim.update_grasps = recording_step, recording_grasps
        self.tm0 = read_timers(sim.data)[_STEP]

    def remove(self):
        if hasattr(self, "sim"):
            del self.sim.step, self.sim.update_grasps


def run_episode(env, policy, seed: int = 0) -> Episode:
    """Play one scripted episode through the harness's loop; shadow-time bare ``mj_step`` over every block."""
    hook = _ShadowHook()
    try:
        ep = play(env, policy, seed=seed, hooks=[hook])
    finally:
        hook.remove()
    sh, sim, info = hook.shadow, hook.sim, ep.info
    return Episode(
        sim_time=float(info["sim_time"]),
        env_steps=ep.steps,
        physics_steps=sh.steps,
        success=ep.success,
        failure_reason=info.get("failure_reason"),
        reset_wall=ep.reset_wall,
        policy_wall=ep.policy_wall,
        env_wall=ep.env_wall - sh.instrument,
        mj_step_timer=float(read_timers(sim.data)[_STEP] - hook.tm0),
        physics_wall=sh.wall,
        physics_cpu=sh.cpu,
        env_cpu=ep.env_cpu - sh.instrument_cpu,
        policy_cpu=ep.policy_cpu,
        physics_timers=sh.timers,
        max_qpos_deviation=sh.dev,
        load=dict(
            zip(("solver_iterations", "ncon", "nefc", "nisland"), np.mean(sh.samples, axis=0).tolist(), strict=True)
        ),
    )


def profile_shares(timers: np.ndarray) -> dict:
    """Shares of ``mj_step`` time: collision, constraint (make + project + solve), the rest; plus every timer."""
    t = dict(zip(TIMERS, timers.tolist(), strict=True))
    step = t["step"]
    if step <= 0:
        return {}
    collision = t["pos_collision"]
    constraint = t["pos_make"] + t["pos_project"] + t["constraint"]
    return {
        "collision_share": collision / step,
        "constraint_share": constraint / step,
        "solver_share": t["constraint"] / step,
        "rest_share": max(0.0, step - collision - constraint) / step,
        "timers_share": {k: v / step for k, v in t.items()},
    }


def fidelity_run(env, policy) -> dict:
    """One run: one shadowed scripted episode → per-run figures."""
    ep = run_episode(env, policy)
    return {
        "sim_time": ep.sim_time,
        "env_steps": ep.env_steps,
        "physics_steps": ep.physics_steps,
        "success": ep.success,
        "failure_reason": ep.failure_reason,
        "episode_wall_s": ep.wall,
        "env_wall_s": ep.env_wall,
        "policy_wall_s": ep.policy_wall,
        "reset_wall_s": ep.reset_wall,
        "physics_wall_s": ep.physics_wall,
        "physics_cpu_s": ep.physics_cpu,
        "env_cpu_s": ep.env_cpu,
        "mj_step_in_episode_s": ep.mj_step_timer,
        "replay_max_qpos_deviation": ep.max_qpos_deviation,
        "physics_steps_per_s": ep.physics_steps / ep.physics_wall,
        "physics_steps_per_cpu_s": ep.physics_steps / ep.physics_cpu,
        "env_steps_per_s": ep.env_steps / ep.env_wall,
        "env_overhead": ep.env_wall / ep.physics_wall - 1.0,
        "env_overhead_cpu": ep.env_cpu / ep.physics_cpu - 1.0,
        "episode_cpu_s": ep.cpu,
        "rtf": ep.sim_time / ep.wall,
        "rtf_cpu": ep.sim_time / ep.cpu,
        "knots_per_core_hour": 3600.0 * ep.success / ep.wall,
        "knots_per_cpu_hour": 3600.0 * ep.success / ep.cpu,
        "python_share": max(0.0, ep.env_wall - ep.mj_step_timer) / ep.env_wall,
        "timers": ep.physics_timers,
        "mean_at_block_ends": ep.load,
    }


def bench_fidelity(fidelity: str, runs: int, log=print) -> dict:
    """``runs`` scripted episodes (+ replays) at one fidelity: per-run list and the summaries' inputs."""
    env = make_env(fidelity)
    policy = scripted_policy("symmetric", env)
    out = []
    try:
        for r in range(runs):
            res = fidelity_run(env, policy)
            log(
                f"  {fidelity} run {r + 1}/{runs}: rtf {res['rtf']:.3f}, {res['physics_steps_per_s']:.0f} "
                f"physics steps/s, overhead {res['env_overhead']:.3f}, success {res['success']}"
            )
            out.append(res)
    finally:
        env.close()
    return {"runs": out}
