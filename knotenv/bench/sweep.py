"""Cost growth for :mod:`knotenv.bench`: ``mj_step`` time against yarn segments and warps in the window.

Each point builds the env with one override, takes a representative mid-knot
state (the scripted episode's state at ``t_mid`` s; if the scripted knot ends
before that for this config, the state after holding the home controls for
``t_home`` s), and times bare ``mj_step`` from it, restarting from the same
state every run. Values the config refuses are skipped with the reason.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from knotenv.bench.episode import make_env
from knotenv.bench.util import loglog_slope, summary
from knotenv.config import ConfigError
from knotenv.eval.episode import run_episode as play
from knotenv.policies.loading import scripted_policy


def mid_state(env, t_mid: float, t_home: float) -> tuple[dict | None, str]:
    """State to time from (None if this config is unstable even at rest), and where it came from."""
    policy = scripted_policy("symmetric", env)
    ep = play(env, policy, seed=0, stop=lambda info: info["sim_time"] >= t_mid - 1e-9)
    info, done = ep.info, not ep.stopped
    reason = None if ep.stopped else info.get("failure_reason")
    sim = env.unwrapped.sim
    if not done:
        sim.update_grasps()
        return sim.get_state(), f"scripted episode at {info['sim_time']:.3f} s (phase {policy.phase_name()})"

    env.reset(seed=0)
    sim = env.unwrapped.sim
    sim.set_ctrl(sim.ctrl_default)
    why = f"the scripted episode ended at {info['sim_time']:.3f} s before {t_mid} s: {reason}"
    if not sim.step(max(1, int(round(t_home / sim.timestep)))):
        return None, f"unstable: {why}; holding the home ctrl for {t_home:.2f} s went unstable too"
    sim.update_grasps()
    return sim.get_state(), f"home ctrl held for {t_home:.2f} s ({why})"


class _Point:
    """One config of a sweep: its env and the mid-knot state to time from."""

    def __init__(self, fidelity: str, key: str, value, count: int, t_mid: float, t_home: float):
        self.key, self.value, self.count = key, value, count
        self.per_step: list[float] = []
        self.cpu_per_step: list[float] = []
        self.env = None
        self.skipped = None
        try:
            self.env = make_env(fidelity, {key: value})
        except ConfigError as e:
            self.skipped = str(e)
            return
        self.state, self.source = mid_state(self.env, t_mid, t_home)
        if self.state is None:
            self.skipped = self.source
            self.env.close()
            return
        self.bad_steps = 0  # mj_step calls that raised MuJoCo's bad-qacc warning (it then resets the data)
        sim = self.env.unwrapped.sim
        sim.set_state(self.state)
        self.ncon, self.nefc = int(sim.data.ncon), int(sim.data.nefc)

    def time(self, steps: int):
        sim = self.env.unwrapped.sim
        m, d = sim.model, sim.data
        sim.set_state(self.state)
        w0 = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        c, t = time.thread_time(), time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        self.per_step.append((time.perf_counter() - t) / steps)
        self.cpu_per_step.append((time.thread_time() - c) / steps)
        self.bad_steps += int(d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number - w0)
        self.finite = bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()) and self.bad_steps == 0

    def result(self, steps: int) -> dict:
        out = {"key": self.key, "value": self.value, "count": self.count}
        if self.skipped:
            return {**out, "skipped": self.skipped}
        sim = self.env.unwrapped.sim
        m = sim.model
        return {
            **out,
            "state": self.source,
            "state_short": self.source.split(" (")[0].replace("scripted episode", "scripted").replace(" held for", ""),
            "timestep": sim.timestep,
            "steps": steps,
            "time_per_step_s": summary(self.per_step),
            "physics_steps_per_s": summary([1.0 / x for x in self.per_step]),
            "cpu_time_per_step_s": summary(self.cpu_per_step),
            "model": {"nbody": m.nbody, "ngeom": m.ngeom, "nv": m.nv, "ncon": self.ncon, "nefc": self.nefc},
            "finite": self.finite,
            "bad_qacc_steps": self.bad_steps,
        }


def _usable(points: list[dict]) -> list[dict]:
    """Points the slope is fitted to: timed and stable; only those timed from the scripted episode if >= 2 are."""
    ok = [p for p in points if "skipped" not in p and p["finite"]]
    scripted = [p for p in ok if p["state"].startswith("scripted")]
    return scripted if len(scripted) >= 2 else ok


def _slope(points: list[dict], field: str = "time_per_step_s") -> float | None:
    ok = _usable(points)
    return loglog_slope([p["count"] for p in ok], [p[field]["median"] for p in ok])


def cost_growth(
    fidelity: str, segments, warps, steps: int, runs: int, t_mid: float = 0.6, t_home: float = 0.2, log=print
) -> dict:
    """``segments``: yarn segment counts; ``warps``: warps in the window (2 targets + 2 × neighbours).

    All points are prepared first, then timed in interleaved rounds (one run of every point per
    round), so a change in the load of the shared cores hits every point alike.
    """
    bad = [w for w in warps if w < 2 or w % 2]
    if bad:
        raise ValueError(f"warps in the window must be even and >= 2 (2 targets + 2 × neighbours), got {bad}")
    pts = [_Point(fidelity, "yarn.segments", n, n, t_mid, t_home) for n in segments]
    pts += [_Point(fidelity, "warp.n_neighbours", (w - 2) // 2, w, t_mid, t_home) for w in warps]
    live = [p for p in pts if not p.skipped]
    try:
        for _ in range(runs):
            for p in live:
                p.time(steps)
    finally:
        for p in live:
            p.env.close()
    res = [p.result(steps) for p in pts]
    for r in res:
        if "skipped" in r:
            log(f"  {r['key']}={r['value']}: skipped ({r['skipped']})")
        else:
            log(
                f"  {r['key']}={r['value']} (count {r['count']}): {r['physics_steps_per_s']['median']:.0f} steps/s "
                f"from {r['state']}"
            )
    seg = [r for r in res if r["key"] == "yarn.segments"]
    war = [r for r in res if r["key"] == "warp.n_neighbours"]
    return {
        "fidelity": fidelity,
        "steps_per_run": steps,
        "segments": {
            "key": "yarn.segments",
            "points": seg,
            "loglog_slope": _slope(seg),
            "slope_counts": [p["count"] for p in _usable(seg)],
            "loglog_slope_cpu": _slope(seg, "cpu_time_per_step_s"),
        },
        "warps": {
            "key": "warp.n_neighbours",
            "count": "warps in the window = 2 + 2 * n_neighbours",
            "points": war,
            "loglog_slope": _slope(war),
            "slope_counts": [p["count"] for p in _usable(war)],
            "loglog_slope_cpu": _slope(war, "cpu_time_per_step_s"),
        },
    }
