"""Where the knot is and what it is: topology plus geometry, from a simulator's state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from knotenv.knots import topology
from knotenv.knots.classify import analyze


@dataclass(frozen=True)
class KnotState:
    knot_class: str
    word: tuple
    wraps: tuple
    tails_between: bool
    center: np.ndarray  # mean of the yarn points near the target warps, m
    height: float  # centre height above the fell, m
    span: tuple = ()  # (first, last) yarn point of the interlaced part (topology.knot_span)


def knot_points(yarn: np.ndarray, left: np.ndarray, right: np.ndarray, radius: float) -> np.ndarray:
    """Yarn points within ``radius`` (in xy) of either target warp at their height."""
    near = np.zeros(len(yarn), dtype=bool)
    for w in (left, right):
        wx, wy = topology.warp_xy(w, yarn[:, 2])
        near |= np.hypot(yarn[:, 0] - wx, yarn[:, 1] - wy) < radius
    return yarn[near] if near.any() else yarn


def observe_knot(yarn: np.ndarray, left: np.ndarray, right: np.ndarray, fell_z: float, radius: float) -> KnotState:
    """Class and word, and where the knot body (the interlaced part of the yarn) is."""
    left, right = topology.warp_line(left), topology.warp_line(right)
    tails = topology.tail_span(yarn, left, right, topology.TAIL_CLEARANCE)  # shared by the three below
    a = analyze(yarn, left, right, span=tails)
    i0, i1 = topology.knot_span(yarn, left, right, span=tails)
    pts = knot_points(yarn[i0 : i1 + 1], left, right, radius)
    c = pts.mean(axis=0)
    word, wraps = tuple(a["word"]), tuple(a["wraps"])
    return KnotState(a["knot_class"], word, wraps, a["tails_between"], c, float(c[2] - fell_z), (i0, i1))


def knot_gap(
    yarn: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    yarn_radius: float,
    warp_radius: float,
    substeps: int = 8,
    span: tuple[int, int] | None = None,
) -> float:
    """Largest yarn–warp surface gap at the knot's crossings, m (0 where the yarn lies on the warp).

    A crossing is where the knot span of the yarn passes a target warp in front of or behind it: in
    the projection onto the warp sheet (the x–z plane), the yarn's x crosses the warp's x. The gap
    there is the distance from the yarn centre-line to the warp axis minus both radii. A tight knot
    lies on its warps at every crossing, so the knot's gap is the largest of these. NaN without a
    crossing. ``span``: the knot span (:attr:`KnotState.span`) of this same yarn, if known.
    """
    left, right = topology.warp_line(left), topology.warp_line(right)
    i0, i1 = span or topology.knot_span(yarn, left, right)
    seg = yarn[i0 : i1 + 1]
    if len(seg) < 2:
        return float("nan")
    t = np.linspace(0.0, 1.0, substeps, endpoint=False)
    pts = (seg[:-1, None, :] * (1 - t)[None, :, None] + seg[1:, None, :] * t[None, :, None]).reshape(-1, 3)
    pts = np.vstack([pts, seg[-1:]])
    gaps = []
    for w in (left, right):
        wx, wy = topology.warp_xy(w, pts[:, 2])
        dx = pts[:, 0] - wx
        for k in np.flatnonzero(np.sign(dx[:-1]) != np.sign(dx[1:])):
            j = k if abs(dx[k]) < abs(dx[k + 1]) else k + 1
            gaps.append(float(np.hypot(dx[j], pts[j, 1] - wy[j])) - yarn_radius - warp_radius)
    if not gaps:
        return float("nan")
    return max(0.0, max(gaps))
