"""Soak test: random actions in every action mode, fidelity and randomization level, and what they do to the scene.

    python -m knotenv.cli.soak --steps N --json OUT [--episodes E] [--levels 0 1 2] [--fidelities fast standard]
        [--modes absolute delta] [--actions uniform bangbang walk] [--max-unstable-rate 0.01] [--max-penetration M]

Action types (one seeded stream per episode):

* ``uniform``: every step a fresh uniform action in [-1, 1];
* ``bangbang``: every step each component is -1 or +1 at random;
* ``walk``: a random walk, σ = 0.1 per step, clipped to [-1, 1], from the rest action (home targets in
  absolute mode, zero speed in delta mode).

Per cell (fidelity, level, mode, action type) the JSON reports the episodes, the episodes that end unstable
(``info["unstable"]``) with their rate and 95 % Wilson interval, the steps at which they went unstable, the episode
seeds that went unstable (to replay them), crashes (an exception out of ``reset``/``step``; the env is rebuilt),
non-finite values (steps whose observation, reward or reward terms are not finite, or whose simulator state is not
finite while the env calls it stable), the largest contact penetration (``-min contact.dist`` at the end of each
env step, with the geom pair) and the largest yarn speed (fastest yarn body, m/s), both over the steps the env
calls stable.

``--steps`` is the total env-step budget, shared evenly by the cells; ``--episodes`` caps the episodes per
cell; each cell plays whole episodes until one of the two is reached. Every episode goes through
:func:`knotenv.eval.episode.run_episode` with a :class:`Probe` hook. Exit status 1 when a cell crashed, saw a
non-finite value or broke a given ``--max-*`` limit (listed under ``violations``).
"""

from __future__ import annotations

import argparse
import json
import time
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

from knotenv.atomic import write_json_atomic
from knotenv.envs.knot import knot_task
from knotenv.eval.episode import run_episode
from knotenv.eval.stats import wilson_interval

ACTIONS = ("uniform", "bangbang", "walk")
WALK_SIGMA = 0.1  # per step, in normalized action units


class SoakPolicy:
    """Random actions of one type; ``seed_episode`` makes each episode's stream depend on its seed only."""

    def __init__(self, env, kind: str, seed: int = 0):
        if kind not in ACTIONS:
            raise ValueError(f"action type {kind!r} is not allowed; choose one of {list(ACTIONS)}")
        self.kind, self.seed = kind, seed
        self.n = env.action_space.shape[0]
        self.rest = knot_task(env).actions.rest_action().astype(np.float64)
        self.rng = np.random.default_rng(seed)
        self.a = self.rest.copy()

    def seed_episode(self, episode_seed: int) -> None:
        self.rng = np.random.default_rng([self.seed, zlib.crc32(self.kind.encode()), int(episode_seed)])

    def reset(self) -> None:
        self.a = self.rest.copy()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if self.kind == "uniform":
            a = self.rng.uniform(-1.0, 1.0, self.n)
        elif self.kind == "bangbang":
            a = self.rng.choice([-1.0, 1.0], self.n)
        else:
            self.a = np.clip(self.a + self.rng.normal(0.0, WALK_SIGMA, self.n), -1.0, 1.0)
            a = self.a
        return a.astype(np.float32), state


def yarn_speeds(sim) -> np.ndarray:
    """Linear speed of each yarn body's origin, m/s (from MuJoCo's com-based ``cvel``)."""
    m, d = sim.model, sim.data
    b = sim.yarn_bodies
    w, v = d.cvel[b, :3], d.cvel[b, 3:]
    r = d.xpos[b] - d.subtree_com[m.body_rootid[b]]
    return np.linalg.norm(v + np.cross(w, r), axis=1)


def max_penetration(sim) -> tuple[float, str | None]:
    """Deepest contact penetration now (m, >= 0) and the geom pair that has it."""
    d = sim.data
    if d.ncon == 0:
        return 0.0, None
    dist = d.contact.dist[: d.ncon]
    i = int(np.argmin(dist))
    if dist[i] >= 0.0:
        return 0.0, None
    g1, g2 = d.contact.geom1[i], d.contact.geom2[i]
    name = lambda g: mujoco.mj_id2name(sim.model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"  # noqa: E731
    return float(-dist[i]), f"{name(g1)}|{name(g2)}"


@dataclass
class Probe:
    """``run_episode`` hook: reads penetration, yarn speed and finiteness after every env step."""

    penetration: float = 0.0
    pair: str | None = None
    yarn_speed: float = 0.0
    nonfinite: int = 0
    unstable_step: int | None = None
    steps: int = 0
    notes: list = field(default_factory=list)

    def on_step(self, env, obs, action, reward, info, policy):
        self.steps += 1
        terms = list(info.get("reward_terms", {}).values())
        if not (np.all(np.isfinite(obs)) and np.isfinite(reward) and np.all(np.isfinite(terms))):
            self.nonfinite += 1
            self.notes.append(f"non-finite obs/reward at step {self.steps}")
        if info.get("unstable"):
            self.unstable_step = self.steps
            return
        sim = knot_task(env).sim
        if not (np.isfinite(sim.data.qpos).all() and np.isfinite(sim.data.qvel).all()):
            self.nonfinite += 1
            self.notes.append(f"non-finite state at step {self.steps} while called stable")
            return
        p, pair = max_penetration(sim)
        if p > self.penetration:
            self.penetration, self.pair = p, pair
        self.yarn_speed = max(self.yarn_speed, float(yarn_speeds(sim).max()))


def _make(env_id: str, fidelity: str, level: int, mode: str, config):
    return gym.make(env_id, fidelity=fidelity, randomize=level, action_mode=mode, config=config)


def soak_cell(
    env_id: str,
    fidelity: str,
    level: int,
    mode: str,
    action: str,
    episodes: int | None,
    steps: int | None,
    config=None,
    seed: int = 0,
    extra_hooks=(),
    max_steps: int | None = None,
) -> dict:
    """Play whole episodes of one action type until ``episodes`` or ``steps`` is reached; the cell's figures.

    ``extra_hooks`` run before the probe after each step (tests use one to inject a fault); ``max_steps`` cuts
    episodes short (for CI only: a cut episode cannot go unstable later, so the rate is then a lower bound).
    """
    if episodes is None and steps is None:
        raise ValueError("give episodes or steps (or both)")
    t0 = time.perf_counter()
    env = _make(env_id, fidelity, level, mode, config)
    policy = SoakPolicy(env, action, seed)
    n = n_steps = unstable = crashes = nonfinite = 0
    pen, pair, speed = 0.0, None, 0.0
    unstable_at, unstable_seeds, crash_msgs, reasons, cut = [], [], [], Counter(), 0
    while (episodes is None or n < episodes) and (steps is None or n_steps < steps):
        probe = Probe()
        try:
            ep = run_episode(env, policy, seed=seed + n, hooks=[*extra_hooks, probe], max_steps=max_steps)
        except Exception as e:  # a crash is what the soak looks for: count it, rebuild the env, go on
            crashes += 1
            crash_msgs.append(f"episode seed {seed + n}: {type(e).__name__}: {e}"[:300])
            env.close()
            env = _make(env_id, fidelity, level, mode, config)
            policy = SoakPolicy(env, action, seed)
            ep = None
        n += 1
        n_steps += probe.steps
        nonfinite += probe.nonfinite
        if probe.penetration > pen:
            pen, pair = probe.penetration, probe.pair
        speed = max(speed, probe.yarn_speed)
        if ep is not None:
            if ep.info.get("unstable"):
                unstable += 1
                unstable_at.append(probe.unstable_step)
                unstable_seeds.append(seed + n - 1)
            reasons[str(ep.info.get("failure_reason"))] += 1
            cut += ep.stopped
    env.close()
    lo, hi = wilson_interval(unstable, n)
    return {
        "fidelity": fidelity,
        "level": level,
        "mode": mode,
        "action": action,
        "episodes": n,
        "steps": n_steps,
        "unstable": unstable,
        "unstable_rate": unstable / n,
        "unstable_ci95": [lo, hi],
        "unstable_at_step": unstable_at,
        "unstable_seeds": unstable_seeds,
        "unstable_in_first_2_steps": sum(s is not None and s <= 2 for s in unstable_at),
        "crashes": crashes,
        "crash_messages": crash_msgs,
        "nonfinite": nonfinite,
        "max_penetration_m": pen,
        "max_penetration_pair": pair,
        "max_yarn_speed_m_s": speed,
        "end_reasons": dict(reasons.most_common()),
        "episodes_cut": cut,
        "wall_s": time.perf_counter() - t0,
    }


def violations(cells: list[dict], max_unstable_rate=None, max_penetration_m=None, max_yarn_speed=None) -> list[str]:
    """What broke: crashes and non-finite values always, the ``max_*`` limits when given."""
    out = []
    for c in cells:
        name = f"{c['fidelity']}/L{c['level']}/{c['mode']}/{c['action']}"
        if c["crashes"]:
            out.append(f"{name}: {c['crashes']} crashes")
        if c["nonfinite"]:
            out.append(f"{name}: {c['nonfinite']} non-finite steps")
        if max_unstable_rate is not None and c["unstable_rate"] > max_unstable_rate:
            out.append(f"{name}: unstable rate {c['unstable_rate']:.3f} > {max_unstable_rate}")
        if max_penetration_m is not None and c["max_penetration_m"] > max_penetration_m:
            out.append(f"{name}: penetration {c['max_penetration_m']:.3g} m > {max_penetration_m} m")
        if max_yarn_speed is not None and c["max_yarn_speed_m_s"] > max_yarn_speed:
            out.append(f"{name}: yarn speed {c['max_yarn_speed_m_s']:.3g} m/s > {max_yarn_speed} m/s")
    return out


def soak(args: argparse.Namespace) -> dict:
    grid = [(f, lvl, m, a) for f in args.fidelities for lvl in args.levels for m in args.modes for a in args.actions]
    per_cell = None if args.steps is None else max(1, args.steps // len(grid))
    cells = []
    for f, lvl, m, a in grid:
        c = soak_cell(
            args.env_id, f, lvl, m, a, args.episodes, per_cell, args.config, args.seed, max_steps=args.max_steps
        )
        cells.append(c)
        if args.verbose:
            print(
                f"{f:8s} L{lvl} {m:8s} {a:8s} unstable {c['unstable']}/{c['episodes']} "
                f"ci [{c['unstable_ci95'][0]:.3f}, {c['unstable_ci95'][1]:.3f}] crashes {c['crashes']} "
                f"nonfinite {c['nonfinite']} pen {c['max_penetration_m'] * 1e3:.3f} mm "
                f"v {c['max_yarn_speed_m_s']:.3g} m/s ({c['wall_s']:.0f} s)",
                flush=True,
            )
    totals = {
        "episodes": sum(c["episodes"] for c in cells),
        "steps": sum(c["steps"] for c in cells),
        "unstable": sum(c["unstable"] for c in cells),
        "crashes": sum(c["crashes"] for c in cells),
        "nonfinite": sum(c["nonfinite"] for c in cells),
    }
    v = violations(cells, args.max_unstable_rate, args.max_penetration, args.max_yarn_speed)
    return {
        "command": vars(args),
        "env_id": args.env_id,
        "steps_per_cell_budget": per_cell,
        "cells": cells,
        "totals": totals,
        "violations": v,
    }


def markdown(cells: list[dict]) -> str:
    """The cells as a Markdown table (unstable episodes with their 95 % Wilson interval, per action type)."""
    lines = [
        "| fidelity | level | mode | actions | unstable | 95 % CI | in first 2 steps | crashes | non-finite "
        "| max penetration (mm) | max yarn speed (m/s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in cells:
        lo, hi = c["unstable_ci95"]
        lines.append(
            f"| {c['fidelity']} | {c['level']} | {c['mode']} | {c['action']} | {c['unstable']}/{c['episodes']} "
            f"| {100 * lo:.1f}–{100 * hi:.1f} % | {c['unstable_in_first_2_steps']} | {c['crashes']} | {c['nonfinite']} "
            f"| {1e3 * c['max_penetration_m']:.2f} | {c['max_yarn_speed_m_s']:.2f} |"
        )
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m knotenv.cli.soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=None, help="total env-step budget, split evenly over the cells")
    p.add_argument("--episodes", type=int, default=None, help="episodes per cell (cap)")
    p.add_argument("--json", help="write the report here (atomically)")
    p.add_argument(
        "--table", nargs="+", metavar="JSON", help="print earlier reports as one Markdown table, run nothing"
    )
    p.add_argument("--env-id", default="knotenv/SymmetricKnot-v0")
    p.add_argument("--levels", type=int, nargs="+", default=[0, 1, 2], choices=[0, 1, 2])
    p.add_argument("--fidelities", nargs="+", default=["fast", "standard"], choices=["fast", "standard"])
    p.add_argument("--modes", nargs="+", default=["absolute", "delta"], choices=["absolute", "delta"])
    p.add_argument("--actions", nargs="+", default=list(ACTIONS), choices=list(ACTIONS))
    p.add_argument("--config", default=None, help="env config YAML (overrides)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed of every cell")
    p.add_argument("--max-steps", type=int, default=None, help="cut episodes after this many steps (CI only)")
    p.add_argument("--max-unstable-rate", type=float, default=None)
    p.add_argument("--max-penetration", type=float, default=None, help="m")
    p.add_argument("--max-yarn-speed", type=float, default=None, help="m/s")
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.table:
        cells = [c for path in args.table for c in json.loads(Path(path).read_text())["cells"]]
        print(markdown(cells))
        return 0
    if not args.json:
        parser().error("--json is required (unless --table)")
    if args.steps is None and args.episodes is None:
        parser().error("give --steps or --episodes (or both)")
    for name in ("steps", "episodes"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser().error(f"--{name}={getattr(args, name)} must be >= 1")
    report = soak(args)
    write_json_atomic(args.json, report)
    t = report["totals"]
    print(
        f"soak: {t['episodes']} episodes, {t['steps']} steps, {t['unstable']} unstable, {t['crashes']} crashes, "
        f"{t['nonfinite']} non-finite -> {args.json}"
    )
    for line in report["violations"]:
        print("VIOLATION", line)
    return 1 if report["violations"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
