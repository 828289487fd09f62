"""Hand-made yarn centre-lines for tests: a Ghiordes knot around the two target warps, or a spoiled one;
the config of a scripted knot that is tied loose."""

from __future__ import annotations

import numpy as np

from knotenv.bench.interleave import FAST_BEFORE
from knotenv.config import KnotEnvConfig

# Fast fidelity at 16 yarn segments (1.9 mm chords) and the standard 0.2 ms step: the scripted symmetric knot
# holds both pulls but never seats on its warps (gap > task.max_gap), so it must fail as too loose.
LOOSE_16 = {**FAST_BEFORE, "yarn.segments": 16}  # the fast model before #12's second round, 16 segments


def ghiordes(
    cfg: KnotEnvConfig,
    *,
    r_wrap: float = 1.2e-3,
    z0: float = 1.0e-3,
    dz: float = 1.1e-3,
    skip_left: bool = False,
    collar_rise: float = 0.0,
) -> np.ndarray:
    """(yarn.segments + 1, 3) equal-arc points from end 0 to end 1 of a symmetric knot of ``cfg``'s yarn on its
    target warps, at x = ±warp.pitch/2, y = 0.

    End 0 leaves the central gap, passes behind the left warp, round its outer side to the front; the
    collar runs across the front; end 1 goes round the right warp the mirror way and leaves the central
    gap. The right wrap sits ``dz`` higher so the two tails do not overlap in the gap; both tails run
    straight out to the front (-y). ``skip_left``: the collar is pulled off the left warp (end 0 just
    lies in front of it), so the yarn wraps one warp only. ``r_wrap``: wrap radius about each warp axis
    (yarn + warp radius = 1 mm is touching). ``collar_rise`` > 0 lifts the collar that far above the upper
    tail (the wraps become helices), so both tails leave the central gap *under* the collar.
    """
    xl, xr = -cfg.warp.pitch / 2, cfg.warp.pitch / 2
    a = np.linspace(0.0, 1.0, 40)
    if skip_left:
        wrap_l = np.array([[xl - r_wrap, -r_wrap, z0], [xl, -r_wrap, z0]])
    else:
        th = a * 1.5 * np.pi  # 0 (centre side) -> 90° (back) -> 180° (outer) -> 270° (front)
        zc = z0 + (dz + collar_rise) * a if collar_rise > 0 else np.full_like(th, z0)
        wrap_l = np.stack([xl + r_wrap * np.cos(th), r_wrap * np.sin(th), zc], 1)
    th = -np.pi / 2 + a * 1.5 * np.pi  # 270° (front) -> 0 (outer) -> 90° (back) -> 180° (centre side)
    zr = z0 + dz + collar_rise * (1 - a) if collar_rise > 0 else np.full_like(th, z0 + dz)
    wrap_r = np.stack([xr + r_wrap * np.cos(th), r_wrap * np.sin(th), zr], 1)
    return _with_tails(cfg, np.vstack([wrap_l, wrap_r]))


def persian(
    cfg: KnotEnvConfig,
    *,
    r_wrap: float = 1.1e-3,
    z0: float = 0.6e-3,
    z_collar: float = 1.6e-3,
    z_right: float = 1.6e-3,
    z1: float = 0.6e-3,
    right_behind: bool = True,
) -> np.ndarray:
    """The points of an asymmetric (Persian) knot of ``cfg``'s yarn, yarn and warps as in :func:`ghiordes`.

    End 0 leaves the central gap at ``z0`` (under the collar), passes behind the left warp, round its outer
    side to the front (the wrap rising to ``z_collar``); the collar crosses the front of the left warp and goes
    back through the central gap to the right warp's centre side (``z_right``), behind it, and end 1 leaves
    the outer gap at ``z1``. Both tails run straight out to the front (-y). ``right_behind=False``: the right end
    passes in front of the right warp instead (a collar round the left warp alone, no Persian knot).
    """
    xl, xr = -cfg.warp.pitch / 2, cfg.warp.pitch / 2
    a = np.linspace(0.0, 1.0, 40)
    th = a * 1.5 * np.pi
    wrap_l = np.stack([xl + r_wrap * np.cos(th), r_wrap * np.sin(th), z0 + (z_collar - z0) * a], 1)
    th = np.pi * (1.0 - a)  # centre side (180°) -> back (90°) -> outer side (0)
    side = 1.0 if right_behind else -1.0
    wrap_r = np.stack([xr + r_wrap * np.cos(th), side * r_wrap * np.sin(th), z_right + (z1 - z_right) * a], 1)
    return _with_tails(cfg, np.vstack([wrap_l, wrap_r]))


def _with_tails(cfg: KnotEnvConfig, core: np.ndarray) -> np.ndarray:
    """``core`` plus both tails straight out to the front (-y), ``yarn.length`` in all, as yarn.segments + 1
    equal-arc points from end 0."""
    length, n = cfg.yarn.length, cfg.yarn.segments
    tail = (length - np.sum(np.linalg.norm(np.diff(core, axis=0), axis=1))) / 2
    u = np.array([0.0, -1.0, 0.0])
    curve = np.vstack(
        [np.linspace(core[0] + tail * u, core[0], 100), core, np.linspace(core[-1], core[-1] + tail * u, 100)]
    )
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(t, s, curve[:, i]) for i in range(3)], 1)
