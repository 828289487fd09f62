"""Loom window builder: tensioned warps, the fell and the last weft.

Each warp is a chain of capsule links on two-hinge joints, hung from a
constant-force tensioner (a z-slide pulled down with the configured tension)
and pinned to the world at its top by a connect equality. A tensioned chain
has the lateral stiffness of a string (4T/L at mid-span), so the tension is
real physics, not a spring constant; its value at rest is read back from the
top constraint force (see :func:`knotenv.sim.Simulator.warp_tensions`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from knotenv.config import FellConfig, WarpConfig
from knotenv.sim.common import FELL, RGBA, SPREADER, WARP, add_bending_hinges, add_capsule_link, collision


def window_x(n_neighbours: int, pitch: float) -> np.ndarray:
    """x of every warp of a regular window, left to right, from the target pair's middle."""
    idx = np.arange(-n_neighbours, n_neighbours + 2) - 0.5  # ... -1.5, -0.5, +0.5, +1.5 ...
    return idx * pitch


def warp_x_positions(cfg: WarpConfig) -> np.ndarray:
    """x of every warp in the window, left to right; targets are the middle two."""
    return window_x(cfg.n_neighbours, cfg.pitch)


def target_indices(cfg: WarpConfig) -> tuple[int, int]:
    return cfg.n_neighbours, cfg.n_neighbours + 1


def warp_segments(cfg: WarpConfig, k: int) -> int:
    """Capsule links of warp ``k`` (a static neighbour is one rigid capsule)."""
    if k in target_indices(cfg):
        return cfg.target_segments
    return 1 if cfg.neighbour_model == "static" else cfg.neighbour_segments


def is_static(cfg: WarpConfig, k: int) -> bool:
    return cfg.neighbour_model == "static" and k not in target_indices(cfg)


def build_warps(cfg: WarpConfig, x_offsets=None, timestep: float = 2e-4, tensions=None) -> mujoco.MjSpec:
    """Warps named ``w{k}_...``; ``x_offsets`` (metres) perturbs each warp's x; ``tensions`` (N, one per
    warp; default ``cfg.tension`` for all) pulls each warp with its own tension.

    The top pin is as stiff as stays stable (time constant 5 timesteps): a soft pin
    would let the 15 N tension stretch it by millimetres. With ``neighbour_model='static'``
    each neighbour warp is a single capsule welded to the world (no joints, pin or tensioner).
    """
    spec = mujoco.MjSpec()
    xs = warp_x_positions(cfg)
    if x_offsets is not None:
        xs = xs + np.asarray(x_offsets)
    tens_k = np.full(len(xs), cfg.tension) if tensions is None else np.asarray(tensions, dtype=float)
    tl, tr = target_indices(cfg)
    length = cfg.z_top - cfg.z_bottom
    for k, x in enumerate(xs):
        is_target = k in (tl, tr)
        nseg = warp_segments(cfg, k)
        seg = length / nseg
        if is_static(cfg, k):
            body = spec.worldbody.add_body(name=f"w{k}_s0", pos=[x, 0.0, cfg.z_bottom])
            g = add_capsule_link(
                body, f"w{k}_g0", length, cfg.radius, "z", rgba=RGBA["warp"], friction=[cfg.friction, 0.005, 0.0001]
            )
            collision(g, WARP, SPREADER)
            body.add_site(name=f"w{k}_top", pos=[0, 0, length], size=[2e-4, 0, 0], group=3)
            continue
        mass = cfg.linear_density * seg * cfg.links.mass_scale
        tens = spec.worldbody.add_body(name=f"w{k}_tensioner", pos=[x, 0.0, cfg.z_bottom])
        tens.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[cfg.radius * 0.5, 0, 0],
            mass=mass,
            contype=0,
            conaffinity=0,
            group=3,
        )
        jt = tens.add_joint(
            name=f"w{k}_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], damping=1e-2, armature=1e-6
        )
        del jt
        parent = tens
        for s in range(nseg):
            body = parent.add_body(name=f"w{k}_s{s}", pos=[0, 0, 0 if s == 0 else seg])
            add_bending_hinges(body, f"w{k}_s{s}", "xy", damping=cfg.links.damping, armature=cfg.links.armature)
            g = add_capsule_link(
                body,
                f"w{k}_g{s}",
                seg,
                cfg.radius,
                "z",
                mass=mass,
                rgba=RGBA["target_warp" if is_target else "warp"],
                friction=[cfg.friction, 0.005, 0.0001],
            )
            collision(g, WARP, SPREADER)
            parent = body
        parent.add_site(name=f"w{k}_top", pos=[0, 0, seg], size=[2e-4, 0, 0], group=3)
        eq = spec.add_equality(
            name=f"w{k}_pin",
            type=mujoco.mjtEq.mjEQ_CONNECT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1=f"w{k}_s{nseg - 1}",
            name2="world",
        )
        eq.data[0:3] = [0, 0, seg]
        eq.data[3:6] = [x, 0, cfg.z_top]
        eq.solref = [5.0 * timestep, 1.0]
        act = spec.add_actuator(name=f"w{k}_tension", target=f"w{k}_slide", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = 0.0
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[0:3] = [-float(tens_k[k]), 0.0, 0.0]
        act.ctrllimited = True
        act.ctrlrange = [0.0, 1.0]
    return spec


def build_fell(cfg: FellConfig, width: float) -> mujoco.MjSpec:
    """The fell as a rigid box topped by the last weft (both collide with the yarn only)."""
    spec = mujoco.MjSpec()
    wr = cfg.weft_radius
    top = cfg.z_top - 2 * wr
    body = spec.worldbody.add_body(name="fell", pos=[0, 0, 0])
    g = body.add_geom(
        name="fell_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0, 0, top - cfg.thickness / 2],
        size=[width / 2, cfg.depth / 2, cfg.thickness / 2],
        rgba=RGBA["fell"],
        friction=[0.8, 0.005, 0.0001],
    )
    collision(g, FELL, 0)
    w = body.add_geom(
        name="weft",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[-width / 2, 0, top + wr, width / 2, 0, top + wr],
        size=[wr, 0, 0],
        rgba=RGBA["weft"],
        friction=[0.8, 0.005, 0.0001],
    )
    collision(w, FELL, 0)
    return spec
