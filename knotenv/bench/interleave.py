"""Old vs new settings on the same scripted episodes, interleaved: a speed *ratio* from one run.

Absolute real-time factors on shared cores move with the load of other processes, so a
lever is measured as a ratio: each seed is played at setting A and at setting B *in
lockstep* (one env step of A, one of B, alternating which goes first), so both sides see
the same machine load to within milliseconds. Each side's thread CPU time per simulated
second (reset, policy and ``env.step``) is summed over the seeds.

``python -m knotenv.bench.interleave --new sim.island=False --fidelity standard --seeds 10000 10001``
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.config import parse_kv
from knotenv.policies.loading import scripted_policy

ENV_ID = "knotenv/SymmetricKnot-v0"
# The speed levers of #12 that stay off, switched on (docs/explanation/speed-levers.md): ``new`` of the bench's
# ratio, the defaults ``old``. Off at standard: with the hinge pairs they cost the scripted knot 13 points at
# level 1 (89 % -> 76 %, 200 episodes each, on the model of that decision).
LEVERS = {
    "standard": {"sim.island": False, "sim.tolerance": 1e-5},
    # fast has its own tolerance (knotenv.config.FAST_OVERRIDES), and the hinge pairs are both fidelities' default;
    # island solving off is left: +1 %, and a posed knot of tests/test_pulltest.py went unstable with it
    "fast": {"sim.island": False},
}
# The lever fields at their values before #12 (standard's defaults before it took the hinge pairs).
PRE_12 = {
    "sim.island": True,
    "sim.tolerance": 1e-8,
    "yarn.joint_type": "ball",
    "warp.neighbour_model": "chain",
    "warp.neighbour_segments": 2,
}

# The earlier standard model (24 uniform yarn segments at a 0.2 ms step, solver caps 30 / 20): ``old`` of the
# bench's standard-model ratio, the standard defaults ``new`` (docs/explanation/speed-levers.md).
STANDARD_BEFORE = {
    "yarn.segments": 24,
    "yarn.tail_segments": 0,
    "sim.timestep": 2e-4,
    "sim.frame_skip": 50,
    "weaver.coupling_solref": 4e-4,
    "sim.iterations": 30,
    "sim.ls_iterations": 20,
    # the fields standard changed with the hinge pairs, at their values before (ball joints, noslip always, sparse)
    "yarn.joint_type": "ball",
    "sim.noslip_phase": "always",
    "sim.jacobian": "auto",
}

# The fast model before issue #12's second round (20 yarn segments at the standard 0.2 ms step): ``old`` of the
# bench's fast-model ratio, the fast defaults ``new`` (docs/explanation/model.md, "Two fidelities").
FAST_BEFORE = {
    "yarn.segments": 20,
    "yarn.tail_segments": 0,
    "yarn.joint_type": "ball",
    "sim.tolerance": 1e-8,
    "sim.timestep": 2e-4,
    "sim.frame_skip": 50,
    "weaver.coupling_solref": 4e-4,
    "sim.iterations": 30,
    "sim.ls_iterations": 20,
    "sim.noslip_phase": "always",
    # the fields fast has changed since, at their values then (the Jacobian layout, the warps, the self-exclusion)
    "sim.jacobian": "auto",
    "warp.target_segments": 3,
    "yarn.self_exclude": 2,
}


@dataclass
class Side:
    config: dict
    cpu: float = 0.0
    sim_time: float = 0.0
    successes: list = field(default_factory=list)
    failures: list = field(default_factory=list)

    @property
    def cpu_per_sim_s(self) -> float:
        return self.cpu / self.sim_time if self.sim_time else float("nan")


class _Run:
    """One scripted episode, advanced one env step at a time; CPU time charged to its side."""

    def __init__(self, env, side: Side, seed: int):
        self.env, self.side, self.u = env, side, env.unwrapped
        c0 = time.thread_time()
        self.policy = scripted_policy(self.u.cfg.task.target, env)
        if hasattr(self.policy, "reset"):
            self.policy.reset()
        self.obs, _ = env.reset(seed=seed)
        self.state, self.first, self.done = None, True, False
        side.cpu += time.thread_time() - c0

    def step(self):
        c0 = time.thread_time()
        a, self.state = self.policy.predict(
            self.obs, state=self.state, episode_start=np.array([self.first]), deterministic=True
        )
        self.obs, _, term, trunc, info = self.env.step(a)
        self.side.cpu += time.thread_time() - c0
        self.first = False
        if term or trunc:
            self.done = True
            self.side.sim_time += self.u.sim.time
            self.side.successes.append(bool(info.get("is_success", False)))
            self.side.failures.append(info.get("failure_reason"))


def interleaved(old: dict, new: dict, fidelity: str, seeds, level: int = 1) -> dict:
    """Play every seed at ``old`` and ``new`` config overrides in lockstep; returns the speed ratio and counts."""
    sides = (Side(dict(old)), Side(dict(new)))
    envs = [gym.make(ENV_ID, config=s.config or None, fidelity=fidelity, randomize=level) for s in sides]
    for i, seed in enumerate(seeds):
        order = (0, 1) if i % 2 == 0 else (1, 0)
        runs = [None, None]
        for k in order:
            runs[k] = _Run(envs[k], sides[k], seed)
        while not (runs[0].done and runs[1].done):
            for k in order:
                if not runs[k].done:
                    runs[k].step()
    for e in envs:
        e.close()
    a, b = sides
    return {
        "fidelity": fidelity,
        "level": level,
        "seeds": list(seeds),
        "old": a.config,
        "new": b.config,
        "old_sim_s": a.sim_time,
        "new_sim_s": b.sim_time,
        "old_cpu_per_sim_s": a.cpu_per_sim_s,
        "new_cpu_per_sim_s": b.cpu_per_sim_s,
        "speedup": a.cpu_per_sim_s / b.cpu_per_sim_s,
        "old_successes": sum(a.successes),
        "new_successes": sum(b.successes),
        "episodes": len(seeds),
        # verified (pull-tested) knots per hour of one core's CPU time, at this level, each setting
        "old_knots_per_cpu_hour": 3600.0 * sum(a.successes) / a.cpu if a.cpu else float("nan"),
        "new_knots_per_cpu_hour": 3600.0 * sum(b.successes) / b.cpu if b.cpu else float("nan"),
        "old_failures": a.failures,
        "new_failures": b.failures,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--old", nargs="*", default=[], help="key=value overrides of the old setting (default: defaults)")
    p.add_argument("--new", nargs="*", default=[], help="key=value overrides of the new setting")
    p.add_argument("--fidelity", default="standard", choices=("standard", "fast"))
    p.add_argument("--level", type=int, default=1)
    p.add_argument("--seeds", type=int, nargs="+", default=[10000, 10001])
    a = p.parse_args(argv)
    r = interleaved(parse_kv(a.old) or {}, parse_kv(a.new) or {}, a.fidelity, a.seeds, a.level)
    print(json.dumps(r))
    return r


if __name__ == "__main__":
    main()
