"""Set a capsule chain's joint angles so its centre-line follows a given polyline.

Used to present the pile in the shape the pile preparation system hands over
(an inverted U in front of the target warps, see docs/explanation/model.md). Pure
kinematics on top of the compiled model: no stepping.
"""

from __future__ import annotations

import mujoco
import numpy as np


def _min_rot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrix taking unit vector a onto unit vector b along the shortest arc."""
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1 + 1e-12:  # opposite: rotate π about any axis ⟂ a
        axis = np.cross(a, [0, 0, 1.0])
        if np.linalg.norm(axis) < 1e-9:
            axis = np.cross(a, [0, 1.0, 0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def _quat(mat: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, mat.reshape(-1))
    return q


def pose_yarn(model: mujoco.MjModel, data: mujoco.MjData, points: np.ndarray, prefix: str = "yarn/"):
    """Write qpos for the two-branch yarn chain of :mod:`knotenv.sim.yarn` to follow ``points`` (N+1, 3)."""
    n = len(points) - 1
    m = n // 2
    u = np.diff(points, axis=0)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    ex = np.array([1.0, 0, 0])

    hinges = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}yj{m + 1}_y") >= 0

    def set_joint(i: int, r_parent: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Turn segment i to world direction d; returns its orientation."""
        if not hinges:
            r_i = _min_rot(r_parent @ ex, d) @ r_parent
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}yj{i}")
            data.qpos[model.jnt_qposadr[j] : model.jnt_qposadr[j] + 4] = _quat(r_parent.T @ r_i)
            return r_i
        # Hinge about y, then about the turned z (MuJoCo applies a body's joints in order):
        # R_y(a) R_z(b) e_x = (cos b cos a, sin b, -cos b sin a) in the parent frame.
        loc = r_parent.T @ d
        b = float(np.arcsin(np.clip(loc[1], -1.0, 1.0)))
        a = float(np.arctan2(-loc[2], loc[0]))
        for ax, ang in (("y", a), ("z", b)):
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}yj{i}_{ax}")
            data.qpos[model.jnt_qposadr[j]] = ang
        ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
        ry = np.array([[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]])
        rz = np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])
        return r_parent @ ry @ rz

    free = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}yarn_free")]
    r_root = _min_rot(ex, u[m])
    data.qpos[free : free + 3] = points[m]
    data.qpos[free + 3 : free + 7] = _quat(r_root)
    r_parent = r_root
    for i in range(m + 1, n):
        r_parent = set_joint(i, r_parent, u[i])
    flip = np.diag([-1.0, -1.0, 1.0])  # the first backward body's fixed 180° yaw
    r_parent = r_root @ flip
    for i in range(m - 1, -1, -1):
        r_parent = set_joint(i, r_parent, -u[i])


def inverted_u(nodes: np.ndarray, half_width: float, bend_radius: float, center, yaw: float = 0.0) -> np.ndarray:
    """Points of an inverted U at arc positions ``nodes`` from its middle (a yarn's
    :func:`~knotenv.sim.yarn.segment_nodes`): a straight base of width 2*half_width along x, legs rising along +z."""
    s = np.asarray(nodes, dtype=float)
    pts = np.zeros((len(s), 3))
    straight = half_width - bend_radius
    arc = np.pi / 2 * bend_radius
    for k, si in enumerate(s):
        a = abs(si)
        sign = 1.0 if si >= 0 else -1.0
        if a <= straight:
            x, z = a, 0.0
        elif a <= straight + arc:
            phi = (a - straight) / bend_radius
            x, z = straight + bend_radius * np.sin(phi), bend_radius * (1 - np.cos(phi))
        else:
            x, z = half_width, bend_radius + (a - straight - arc)
        pts[k] = [sign * x, 0.0, z]
    c, sn = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
    return pts @ rot.T + np.asarray(center)
