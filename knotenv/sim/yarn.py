"""Pile yarn builder: a chain of capsules on hinge pairs (or ball joints) with bending stiffness.

The free joint sits on the middle segment and the chain grows in two
branches, which keeps the kinematic tree shallow (better conditioned than a
48-deep chain). Segment bodies are named ``seg{i}`` in yarn order, from end 0
(presented on the weaver's left) to end 1. The yarn starts straight along +x.
Joint stiffness is EI / segment length (discrete elastic rod).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from knotenv.config import YarnConfig
from knotenv.sim.common import RGBA, YARN, YARN_AFFINITY, collision


def segment_length(cfg: YarnConfig) -> float:
    return cfg.length / cfg.segments


def segment_mass(cfg: YarnConfig) -> float:
    """Scaled mass of one segment (real mass × ``mass_scale``)."""
    return cfg.density * math.pi * cfg.radius**2 * segment_length(cfg) * cfg.mass_scale


def build_yarn(cfg: YarnConfig, center=(0.0, 0.0, 0.0), yaw: float = 0.0) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    n = cfg.segments
    seg = segment_length(cfg)
    mass = segment_mass(cfg)
    m = n // 2
    k = cfg.bending_stiffness / seg
    # Middle segment m spans [P_m, P_m+1]; place it so the yarn is centred on ``center``.
    start = -cfg.length / 2 + m * seg
    c, s = math.cos(yaw), math.sin(yaw)
    pos = np.asarray(center) + np.array([c * start, s * start, 0.0])
    quat = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    root = spec.worldbody.add_body(name=f"seg{m}", pos=pos.tolist(), quat=quat)
    root.add_freejoint(name="yarn_free")
    _add_capsule(root, m, seg, mass, cfg, forward=True)
    parent = root
    for i in range(m + 1, n):  # forward branch toward end 1
        b = parent.add_body(name=f"seg{i}", pos=[seg, 0, 0])
        _add_joint(b, i, k, cfg)
        _add_capsule(b, i, seg, mass, cfg, forward=True)
        parent = b
    parent.add_site(name="end1", pos=[seg, 0, 0], size=[2e-4, 0, 0], group=3)
    parent = root
    for i in range(m - 1, -1, -1):  # backward branch toward end 0; body frame at P_{i+1}, pointing to P_i
        b = parent.add_body(
            name=f"seg{i}",
            pos=[0, 0, 0] if i == m - 1 else [seg, 0, 0],
            quat=[0, 0, 0, 1] if i == m - 1 else [1, 0, 0, 0],
        )
        _add_joint(b, i, k, cfg)
        _add_capsule(b, i, seg, mass, cfg, forward=False)
        parent = b
    parent.add_site(name="end0", pos=[seg, 0, 0], size=[2e-4, 0, 0], group=3)
    if cfg.self_collision:
        for i in range(n):
            for j in range(i + 2, min(n, i + cfg.self_exclude + 1)):
                spec.add_exclude(bodyname1=f"seg{i}", bodyname2=f"seg{j}")
    return spec


def _add_joint(body, i: int, k: float, cfg: YarnConfig):
    """A ball joint ``yj{i}``, or (``joint_type='hinge_pair'``) two bending hinges ``yj{i}_y``/``yj{i}_z``.

    The segment lies along its body's x axis, so the hinges about y and z bend it and only the twist
    about the yarn's own axis is lost; a round yarn's twist does not change its centre line.
    """
    kw = dict(stiffness=k, damping=cfg.damping, armature=cfg.armature)
    if cfg.joint_type == "ball":
        body.add_joint(name=f"yj{i}", type=mujoco.mjtJoint.mjJNT_BALL, **kw)
        return
    for ax, axis in (("y", [0, 1, 0]), ("z", [0, 0, 1])):
        body.add_joint(name=f"yj{i}_{ax}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, **kw)


def _add_capsule(body, i: int, seg: float, mass: float, cfg: YarnConfig, forward: bool):
    g = body.add_geom(
        name=f"yg{i}",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, seg, 0, 0],
        size=[cfg.radius, 0, 0],
        mass=mass,
        rgba=RGBA["yarn"],
        friction=[cfg.friction, 0.005, 0.0001],
        condim=3,
    )
    collision(g, YARN, YARN_AFFINITY if cfg.self_collision else YARN_AFFINITY & ~YARN)
    body.gravcomp = 1.0
    del forward
