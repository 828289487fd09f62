"""What a kinematic weaver could save per ``mj_step``: ``python -m knotenv.bench.rigid_weaver --fidelity fast``.

Issue #12 lists "mechanism drives that need no dynamics, as kinematic or mocap bodies" as an untried lever.
This probe bounds it without building it. It plays one scripted symmetric episode (level 1, ``--seed``) and,
at each of :data:`STATE_STEPS`, rebuilds the scene with every weaver joint removed: each weaver body is fixed
to its parent at its current pose, the weaver's actuators and joint couplings go, and the yarn, warps, grasps
and handler clamps keep their state. A kinematic weaver would be like this model: its bodies move, but none of
its degrees of freedom is in the solver's island with the yarn. It then times bare ``mj_step`` from both states
(a few steps, best of several, thread CPU time). It measures cost only: the rigid weaver's trajectory differs
(it neither moves nor yields), so the knot is not judged here.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.bench.episode import scripted_states
from knotenv.bench.util import save_report
from knotenv.config import FIDELITIES
from knotenv.sim.scene import build_scene

STATE_STEPS = (40, 60, 80, 100, 120, 140, 160, 180, 195)  # env steps of the scripted episode (reach .. beat)
_QPOS = {0: 7, 1: 4, 2: 1, 3: 1}  # free, ball, slide, hinge
_DOF = {0: 6, 1: 3, 2: 1, 3: 1}


def rigid_weaver_copy(sim) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The scene of ``sim`` with the weaver frozen at its current pose (no weaver DoF), in the same state."""
    m, d = sim.model, sim.data
    spec = build_scene(sim.cfg, sim.pose)
    inv = np.zeros(4)
    for b in spec.bodies:
        if not b.name.startswith("weaver/"):
            continue
        i = m.body(b.name).id
        p = m.body_parentid[i]
        mujoco.mju_negQuat(inv, d.xquat[p])
        pos, quat = np.zeros(3), np.zeros(4)
        mujoco.mju_rotVecQuat(pos, d.xpos[i] - d.xpos[p], inv)
        mujoco.mju_mulQuat(quat, inv, d.xquat[i])
        chain, f = [], b.frame  # attach frames (the knot site): the body's pose is relative to the innermost
        while f is not None:
            chain.append(f)
            f = f.frame
        finv = np.zeros(4)
        for f in reversed(chain):  # outermost first: peel each frame off the pose relative to the parent
            mujoco.mju_negQuat(finv, np.asarray(f.quat, dtype=float))
            mujoco.mju_rotVecQuat(pos, pos - np.asarray(f.pos), finv)
            mujoco.mju_mulQuat(quat, finv, quat.copy())
        b.pos, b.quat = pos, quat
    for j in [j for j in spec.joints if j.name.startswith("weaver/")]:
        spec.delete(j)
    for a in list(spec.actuators):  # every actuator drives a weaver joint
        spec.delete(a)
    for e in [e for e in spec.equalities if e.type == mujoco.mjtEq.mjEQ_JOINT]:  # the weaver's joint couplings
        spec.delete(e)
    m2 = spec.compile()
    d2 = mujoco.MjData(m2)
    for j in range(m2.njnt):
        src = m.joint(m2.joint(j).name).id
        t = int(m2.jnt_type[j])
        a, b = m2.jnt_qposadr[j], m.jnt_qposadr[src]
        d2.qpos[a : a + _QPOS[t]] = d.qpos[b : b + _QPOS[t]]
        a, b = m2.jnt_dofadr[j], m.jnt_dofadr[src]
        d2.qvel[a : a + _DOF[t]] = d.qvel[b : b + _DOF[t]]
        d2.qacc_warmstart[a : a + _DOF[t]] = d.qacc_warmstart[b : b + _DOF[t]]
    for e in range(m2.neq):
        src = m.equality(m2.equality(e).name).id
        m2.eq_data[e] = m.eq_data[src]
        d2.eq_active[e] = d.eq_active[src]
    m2.opt.noslip_iterations = m.opt.noslip_iterations
    d2.time = d.time
    mujoco.mj_forward(m2, d2)
    return m2, d2


def step_cost(m, d, steps: int = 2, repeats: int = 15) -> tuple[float, int]:
    """Best-of-``repeats`` thread CPU seconds per bare ``mj_step`` from the state ``d``; and its main island's nv."""
    best, nv = float("inf"), 0
    for _ in range(repeats):
        x = mujoco.MjData(m)
        mujoco.mj_copyData(x, m, d)
        t0 = time.thread_time()
        mujoco.mj_step(m, x, nstep=steps)
        best = min(best, (time.thread_time() - t0) / steps)
        nv = int(max(x.island_nv[: x.nisland])) if x.nisland else 0
    return best, nv


def probe(fidelity: str, seed: int = 10000, level: int = 1) -> dict:
    rows = []
    for i, sim in scripted_states(fidelity, seed, level, STATE_STEPS):
        m2, d2 = rigid_weaver_copy(sim)
        full, nv_full = step_cost(sim.model, sim.data)
        rigid, nv_rigid = step_cost(m2, d2)
        rows.append({"step": i, "full_us": full * 1e6, "rigid_us": rigid * 1e6, "island_nv": [nv_full, nv_rigid]})
    total = sum(r["full_us"] for r in rows) / sum(r["rigid_us"] for r in rows)
    return {"fidelity": fidelity, "seed": seed, "level": level, "states": rows, "ratio_summed": total}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m knotenv.bench.rigid_weaver", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fidelity", choices=FIDELITIES, default="fast")
    ap.add_argument("--seed", type=int, default=10000)
    ap.add_argument("--json", default=None, metavar="OUT.json")
    args = ap.parse_args(argv)
    r = probe(args.fidelity, args.seed)
    for row in r["states"]:
        print(
            f"step {row['step']:3d}: full {row['full_us']:5.0f} us (island nv {row['island_nv'][0]}), rigid weaver "
            f"{row['rigid_us']:5.0f} us (nv {row['island_nv'][1]}): x{row['full_us'] / row['rigid_us']:.2f}"
        )
    print(f"summed over the states: x{r['ratio_summed']:.2f}")
    return save_report(args.json, r)


if __name__ == "__main__":
    raise SystemExit(main())
