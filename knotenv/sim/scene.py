"""Assemble the knot scene from its parts, each attached with a name prefix.

``loom/`` warps, ``fell/`` fell and weft, ``yarn/`` pile yarn, ``weaver/`` the
end effector and PPP arm. Cross-part elements (the grasp equalities between
grippers and the yarn ends, and contact exclusions between a gripper pad and
the segment it holds) are added here, after attaching.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from knotenv.config import KnotEnvConfig
from knotenv.sim import neighbour_knot, warps, weaver, weft, yarn
from knotenv.sim.contacts import apply_contact_params

# The pile handler (Fig. 6.17) holds the presented pile at its ends and middle until the
# knotting grippers take it: connect equalities ``handler_0/1/mid`` to the world, set at reset.
# (equality name, gripper site body, yarn segment index (0 or -1))
GRASPS = (
    ("grasp_l", "weaver/finger_l_tip", 0),
    ("grasp_r", "weaver/finger_r_tip", -1),
    ("pile_0", "weaver/pile", 0),
    ("pile_1", "weaver/pile", -1),
)


@dataclass
class ScenePose:
    """Per-episode geometry perturbations (from randomization); zeros are nominal."""

    warp_dx: np.ndarray | None = None  # (W,) x offsets of each warp, m
    warp_tension: np.ndarray | None = None  # (W,) tension of each warp, N (None: warp.tension for all)
    yarn_offset: tuple = (0.0, 0.0, 0.0)  # presented pile offset, m
    yarn_yaw: float = 0.0  # presented pile rotation about z, rad


def build_scene(cfg: KnotEnvConfig, pose: ScenePose | None = None, with_weft: bool = False) -> mujoco.MjSpec:
    """The knot scene; ``with_weft`` adds the next weft, its carrier and the sley's dents (:mod:`knotenv.sim.weft`)
    for the woven hold test."""
    pose = pose or ScenePose()
    s = mujoco.MjSpec()
    s.modelname = "knot_scene"
    o = s.option
    sc = cfg.sim
    o.timestep = sc.timestep
    o.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{sc.integrator.upper()}")
    o.solver = getattr(mujoco.mjtSolver, f"mjSOL_{sc.solver.upper()}")
    o.cone = getattr(mujoco.mjtCone, f"mjCONE_{sc.cone.upper()}")
    o.iterations = sc.iterations
    o.ls_iterations = sc.ls_iterations
    o.jacobian = getattr(mujoco.mjtJacobian, f"mjJAC_{sc.jacobian.upper()}")
    o.tolerance = sc.tolerance
    o.noslip_iterations = sc.noslip_iterations
    o.impratio = sc.impratio
    if not sc.island:
        o.disableflags |= mujoco.mjtDisableBit.mjDSBL_ISLAND
    s.visual.global_.offwidth = 960
    s.visual.global_.offheight = 720
    s.stat.center = [0, 0, cfg.fell.z_top + cfg.weaver.knot_height]
    s.stat.extent = 0.04
    s.worldbody.add_light(pos=[0.0, -0.15, 0.15], dir=[0, 1, -1], diffuse=[0.8, 0.8, 0.8])
    s.worldbody.add_light(pos=[0.0, 0.15, 0.15], dir=[0, -1, -1], diffuse=[0.4, 0.4, 0.4])
    _cameras(s, cfg)

    width = (2 * cfg.warp.n_neighbours + 4) * cfg.warp.pitch
    z0 = cfg.fell.z_top + cfg.weaver.knot_height
    loom = warps.build_warps(cfg.warp, pose.warp_dx, cfg.sim.timestep, pose.warp_tension)
    s.attach(loom, prefix="loom/", frame=s.worldbody.add_frame())
    s.attach(warps.build_fell(cfg.fell, width), prefix="fell/", frame=s.worldbody.add_frame())
    center = np.array([0.0, cfg.weaver.present_y, z0]) + np.asarray(pose.yarn_offset)
    s.attach(yarn.build_yarn(cfg.yarn, center=center, yaw=pose.yarn_yaw), prefix="yarn/", frame=s.worldbody.add_frame())
    s.attach(weaver.build_weaver(cfg.weaver, cfg.warp), prefix="weaver/", frame=s.worldbody.add_frame(pos=[0, 0, z0]))
    if cfg.fell.neighbour_knot:
        nk = neighbour_knot.build_neighbour_knot(yarn.segment_lengths(cfg.yarn), cfg.fell.neighbour_knot_radius)
        s.attach(nk, prefix=neighbour_knot.PREFIX, frame=s.worldbody.add_frame())
    if with_weft:
        s.attach(weft.build_weft(cfg), prefix=weft.PREFIX, frame=s.worldbody.add_frame())

    n = cfg.yarn.segments
    for name, body, seg in GRASPS:
        idx = seg % n
        eq = s.add_equality(
            name=name,
            type=mujoco.mjtEq.mjEQ_CONNECT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1=f"yarn/seg{idx}",
            name2=body,
        )
        eq.active = False
        eq.solref = [cfg.weaver.grip_solref, 1.0]
    m = n // 2
    for name, idx in (("handler_0", 0), ("handler_1", n - 1), ("handler_mid", m)):
        eq = s.add_equality(
            name=name,
            type=mujoco.mjtEq.mjEQ_CONNECT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1=f"yarn/seg{idx}",
            name2="world",
        )
        eq.active = True
        eq.solref = [cfg.weaver.grip_solref, 1.0]
    for side, idx in (("l", 0), ("r", n - 1)):
        for j in (idx, idx + (1 if idx == 0 else -1)):
            s.add_exclude(bodyname1=f"weaver/finger_{side}_tip", bodyname2=f"yarn/seg{j}")
    apply_contact_params(s, cfg)
    if with_weft:
        weft.park(s)
        weft.add_locks(s, cfg)
    return s


def _cameras(s: mujoco.MjSpec, cfg: KnotEnvConfig):
    z = cfg.fell.z_top + cfg.weaver.knot_height
    d = 0.06
    zc = z + 0.004
    s.worldbody.add_camera(name="front", pos=[0, -d, zc], xyaxes=[1, 0, 0, 0, 0, 1], fovy=22)
    s.worldbody.add_camera(name="side", pos=[d, 0, zc], xyaxes=[0, 1, 0, 0, 0, 1], fovy=22)
    s.worldbody.add_camera(name="top", pos=[0, 0, z + 0.025], xyaxes=[1, 0, 0, 0, 1, 0], fovy=40)
    s.worldbody.add_camera(
        name="closeup", pos=[0.012, -0.03, z + 0.012], xyaxes=[0.93, 0.37, 0, -0.1, 0.25, 0.96], fovy=30
    )
