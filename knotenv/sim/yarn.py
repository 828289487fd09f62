"""Pile yarn builder: a chain of capsules on hinge pairs (or ball joints) with bending stiffness.

Segments are all the same length, or (``yarn.tail_segments``) longer on the two free tails.

The free joint sits on the middle segment and the chain grows in two
branches, which keeps the kinematic tree shallow (better conditioned than a
48-deep chain). Segment bodies are named ``seg{i}`` in yarn order, from end 0
(presented on the weaver's left) to end 1. The yarn starts straight along +x.
Joint stiffness is EI over the mean length of the two segments it joins (a discrete elastic rod).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from knotenv.config import YarnConfig
from knotenv.sim.common import RGBA, YARN, YARN_AFFINITY, add_bending_hinges, add_capsule_link, collision


def segment_lengths(cfg: YarnConfig) -> np.ndarray:
    """(segments,) length of each segment in yarn order, m.

    Uniform (``yarn.tail_segments`` 0), or graded: the middle ``yarn.core_length`` split evenly into
    ``segments - 2 * tail_segments`` and each tail evenly into ``tail_segments`` longer ones. Only the core
    wraps the warps, and a tight wrap needs short chords there (docs/explanation/speed-levers.md).
    """
    n, t = cfg.segments, cfg.tail_segments
    if t == 0:
        return np.full(n, cfg.length / n)
    tail = (cfg.length - cfg.core_length) / (2 * t)
    if tail <= 0.0:
        raise ValueError(f"yarn.core_length={cfg.core_length} leaves no tail on a {cfg.length} m yarn")
    out = np.full(n, cfg.core_length / (n - 2 * t))
    out[:t] = out[n - t :] = tail
    return out


def segment_nodes(cfg: YarnConfig) -> np.ndarray:
    """(segments + 1,) arc position of each segment's ends from the yarn's middle, m (-length/2 to +length/2)."""
    if cfg.tail_segments == 0:
        return np.linspace(-cfg.length / 2, cfg.length / 2, cfg.segments + 1)
    s = np.concatenate([[0.0], np.cumsum(segment_lengths(cfg))])
    return s - s[-1] / 2


def segment_masses(cfg: YarnConfig) -> np.ndarray:
    """Scaled mass of each segment (real mass × ``links.mass_scale``), kg."""
    return cfg.density * math.pi * cfg.radius**2 * segment_lengths(cfg) * cfg.links.mass_scale


def build_yarn(cfg: YarnConfig, center=(0.0, 0.0, 0.0), yaw: float = 0.0) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    n = cfg.segments
    lengths = segment_lengths(cfg).tolist()
    masses = segment_masses(cfg).tolist()
    m = n // 2

    def k(i: int, j: int) -> float:
        """Joint stiffness between segments i and j: EI over the joint's share of the two (a discrete rod)."""
        return cfg.bending_stiffness / ((lengths[i] + lengths[j]) / 2)

    # Middle segment m spans [P_m, P_m+1]; place it so the yarn is centred on ``center``.
    start = float(segment_nodes(cfg)[m])
    c, s = math.cos(yaw), math.sin(yaw)
    pos = np.asarray(center) + np.array([c * start, s * start, 0.0])
    quat = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    root = spec.worldbody.add_body(name=f"seg{m}", pos=pos.tolist(), quat=quat)
    root.add_freejoint(name="yarn_free")
    _add_capsule(root, m, lengths[m], masses[m], cfg)
    parent = root
    for i in range(m + 1, n):  # forward branch toward end 1
        b = parent.add_body(name=f"seg{i}", pos=[lengths[i - 1], 0, 0])
        _add_joint(b, i, k(i - 1, i), cfg)
        _add_capsule(b, i, lengths[i], masses[i], cfg)
        parent = b
    parent.add_site(name="end1", pos=[lengths[n - 1], 0, 0], size=[2e-4, 0, 0], group=3)
    parent = root
    for i in range(m - 1, -1, -1):  # backward branch toward end 0; body frame at P_{i+1}, pointing to P_i
        b = parent.add_body(
            name=f"seg{i}",
            pos=[0, 0, 0] if i == m - 1 else [lengths[i + 1], 0, 0],
            quat=[0, 0, 0, 1] if i == m - 1 else [1, 0, 0, 0],
        )
        _add_joint(b, i, k(i, i + 1), cfg)
        _add_capsule(b, i, lengths[i], masses[i], cfg)
        parent = b
    parent.add_site(name="end0", pos=[lengths[0], 0, 0], size=[2e-4, 0, 0], group=3)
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
    kw = dict(stiffness=k, damping=cfg.links.damping, armature=cfg.links.armature)
    if cfg.joint_type == "ball":
        body.add_joint(name=f"yj{i}", type=mujoco.mjtJoint.mjJNT_BALL, **kw)
        return
    add_bending_hinges(body, f"yj{i}", **kw)


def _add_capsule(body, i: int, seg: float, mass: float, cfg: YarnConfig):
    g = add_capsule_link(
        body, f"yg{i}", seg, cfg.radius, mass=mass, rgba=RGBA["yarn"], friction=[cfg.friction, 0.005, 0.0001], condim=3
    )
    collision(g, YARN, YARN_AFFINITY if cfg.self_collision else YARN_AFFINITY & ~YARN)
    body.gravcomp = 1.0
