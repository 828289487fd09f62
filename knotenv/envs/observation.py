"""The knot task's state observation: its named layout, the vector built each step, and its decoding.

A flat float32 vector with a named layout (``env.unwrapped.obs_layout``,
field name → slice; ``env.unwrapped.decode_obs(obs)`` gives the fields in SI units).
Positions are in millimetres relative to the knot site (centre of the target
pair, on the warp sheet, at the knot height); joint positions are normalized to
[-1, 1] over each actuator's range.

=================  =====  ==========================================================
field              size   meaning
=================  =====  ==========================================================
joint_pos          A      actuated joint positions, normalized to [-1, 1] (order: ``actuators``)
joint_vel          A      actuated joint velocities, in range-widths per second / 10
yarn_keypoints     3K     K points along the yarn centre-line, end 0 first, mm
warp_left          3M     M points along the left target warp, bottom first, mm
warp_right         3M     M points along the right target warp, mm
grip_state         G      grasp active: left finger, right finger, pile end 0, pile end 1
wraps              2      signed winding turns around the left and right target warp
time               1      sim time / time limit
=================  =====  ==========================================================

With ``task.learning_obs`` the fields of :mod:`knotenv.envs.learn_obs` follow (``ctrl_target``,
``ends_to_grippers``, ``ends_to_gap``); the fields above keep their slices.

A is the number of actuators (12) and G of grasps (4). The layout is derived from
those lists (:func:`make_layout`).
"""

from __future__ import annotations

import functools

import numpy as np

from knotenv.envs import learn_obs
from knotenv.sim.scene import GRASPS

_N_GRASPS = len(GRASPS)  # the grip_state fields


def make_layout(
    n_actuators: int, n_grasps: int, yarn_keypoints: int, warp_keypoints: int, learning_obs: bool = False
) -> dict[str, slice]:
    """Field name → slice of the flat observation; sizes follow the actuator and grasp lists."""
    sizes = [
        ("joint_pos", n_actuators),
        ("joint_vel", n_actuators),
        ("yarn_keypoints", 3 * yarn_keypoints),
        ("warp_left", 3 * warp_keypoints),
        ("warp_right", 3 * warp_keypoints),
        ("grip_state", n_grasps),
        ("wraps", 2),
        ("time", 1),
    ]
    if learning_obs:
        sizes += learn_obs.sizes(n_actuators, n_grasps)
    out, i = {}, 0
    for name, n in sizes:
        out[name] = slice(i, i + n)
        i += n
    return out


def state_vector(sim, snap: dict, wraps: tuple, task, site: np.ndarray, actions) -> np.ndarray:
    """This step's observation from the simulator, the step's snapshot (``KnotEnv._capture``: yarn and warp points,
    the flag list), the knot's wraps, ``task`` (a ``TaskConfig``), the knot site and the action map."""
    lo, span = sim.ctrl_lo, sim.ctrl_span
    q = sim.joint_positions()  # (copies: scaled in place, the same operations as 2 (q - lo) / span - 1)
    q -= lo
    q *= 2.0
    q /= span
    q -= 1.0
    qd = sim.joint_velocities()
    qd /= span
    qd /= 10.0
    yarn, w = snap["yarn"], snap["warps"]
    idx, widx = _obs_indices(len(yarn), w.shape[1], sim.target_warps, task.yarn_keypoints, task.warp_keypoints)
    points = np.concatenate((yarn[idx], w[widx]))  # yarn, then left and right warp keypoints (one gather)
    points -= site
    points *= 1e3
    flags = snap["flags"]  # the grasps first, in GRASPS order: the grip_state fields
    parts = [
        q,
        qd,
        points.ravel(),
        np.array([*flags[:_N_GRASPS], *wraps, sim.time / task.time_limit], dtype=float),
    ]  # grip states, wraps and time in one array
    if task.learning_obs:
        parts += [
            actions.normalized_targets(),
            (learn_obs.ends_to_grippers(sim) * 1e3).ravel(),
            (learn_obs.ends_to_gap(sim, w, site[2]) * 1e3).ravel(),
        ]
    obs = np.concatenate(parts, dtype=np.float32)  # (the cast astype would make, in the same pass)
    if not np.isfinite(np.add.reduce(obs)):  # (the rare case, one test for all: a NaN or inf makes the sum one)
        obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
    return obs


def decode(
    obs: np.ndarray, layout: dict[str, slice], sim, site: np.ndarray, time_limit: float
) -> dict[str, np.ndarray]:
    """Named observation fields in SI units (positions in world metres)."""
    o = np.asarray(obs, dtype=np.float64)
    f = {k: o[..., v] for k, v in layout.items()}
    lo, hi = sim.ctrl_lo, sim.ctrl_hi
    out = {
        "joint_pos": lo + (f["joint_pos"] + 1.0) * 0.5 * (hi - lo),
        "joint_vel": f["joint_vel"] * 10.0 * (hi - lo),
        "yarn_keypoints": f["yarn_keypoints"].reshape(-1, 3) / 1e3 + site,
        "warp_left": f["warp_left"].reshape(-1, 3) / 1e3 + site,
        "warp_right": f["warp_right"].reshape(-1, 3) / 1e3 + site,
        "grip_state": f["grip_state"] > 0.5,
        "wraps": f["wraps"],
        "time": f["time"] * time_limit,
    }
    if "ctrl_target" in f:
        out["ctrl_target"] = lo + (f["ctrl_target"] + 1.0) * 0.5 * (hi - lo)
        out["ends_to_grippers"] = f["ends_to_grippers"].reshape(-1, 3) / 1e3
        out["ends_to_gap"] = f["ends_to_gap"].reshape(-1, 3) / 1e3
    return out


def _keypoints(n: int, k: int) -> np.ndarray:
    """Indices of ``k`` evenly spread points of ``n`` (the observation's keypoints)."""
    return np.linspace(0, n - 1, k).round().astype(int)


@functools.cache
def _obs_indices(n_yarn: int, n_warp: int, targets: tuple[int, int], k_yarn: int, k_warp: int):
    """The observation's keypoints: yarn point indices, and (warp, point) indices of the left then the right
    target warp's keypoints (one fancy index of the (W, M, 3) warps); built once per layout."""
    idx, widx = _keypoints(n_yarn, k_yarn), _keypoints(n_warp, k_warp)
    rows = np.repeat(np.asarray(targets), len(widx))
    out = idx, (rows, np.tile(widx, 2))
    for a in (idx, *out[1]):
        a.flags.writeable = False
    return out
