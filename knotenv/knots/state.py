"""Where the knot is and what it is: topology plus geometry, from a simulator's state."""

from __future__ import annotations

import functools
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


def with_wraps(k: KnotState, wraps: tuple) -> KnotState:
    """``dataclasses.replace(k, wraps=wraps)`` without the frozen ``__init__`` (0.7 µs instead of 3.3; every env step
    while the yarn is held)."""
    new = object.__new__(KnotState)
    new.__dict__.update(k.__dict__)
    new.__dict__["wraps"] = wraps
    return new


def knot_points(yarn: np.ndarray, left: np.ndarray, right: np.ndarray, radius: float, *, xy=None) -> np.ndarray:
    """Yarn points within ``radius`` (in xy) of either target warp at their height (``xy``: each warp's
    (x, y) at these points, if known)."""
    near = np.zeros(len(yarn), dtype=bool)
    for k, w in enumerate((left, right)):
        wx, wy = topology.warp_xy(w, yarn[:, 2]) if xy is None else xy[k]
        near |= np.hypot(yarn[:, 0] - wx, yarn[:, 1] - wy) < radius
    return yarn[near] if near.any() else yarn


def observe_knot(yarn: np.ndarray, left: np.ndarray, right: np.ndarray, fell_z: float, radius: float) -> KnotState:
    """Class and word, and where the knot body (the interlaced part of the yarn) is."""
    left, right = topology.warp_line(left), topology.warp_line(right)
    at = topology.sample_warps(yarn, left, right)  # each warp at each yarn point, once for all below
    tails = topology.tail_span(yarn, left, right, topology.TAIL_CLEARANCE, at=at)  # shared by the three below
    a = analyze(yarn, left, right, span=tails, at=at)
    i0, i1 = topology.knot_span(yarn, left, right, span=tails, at=at)
    s = slice(i0, i1 + 1)
    pts = knot_points(yarn[s], left, right, radius, xy=((at.lx[s], at.ly[s]), (at.rx[s], at.ry[s])))
    c = pts.mean(axis=0)
    word, wraps = tuple(a["word"]), tuple(a["wraps"])
    return KnotState(a["knot_class"], word, wraps, a["tails_between"], c, float(c[2] - fell_z), (i0, i1))


def knot_wraps(yarn: np.ndarray, left: np.ndarray, right: np.ndarray) -> tuple[float, float]:
    """The wraps alone (turns about each target warp), the same numbers as :func:`observe_knot`'s.

    The env's every-step path (``task.knot_check_every``): :func:`~knotenv.knots.topology.turns_pair` (the
    arithmetic of :func:`~knotenv.knots.topology.winding_pair`) over preallocated rows, on the warps sampled
    straight from their columns, for warps that come bottom to top (a simulated warp does; others go through
    :func:`~knotenv.knots.topology.warp_line` and :func:`~knotenv.knots.topology.sample_warps`). Bit-identical
    to ``winding_pair`` (tested); it saves the intermediate arrays, a third of this per-step cost.
    """
    lz, rz = left[:, 2], right[:, 2]
    if not (topology.ascending(lz) and topology.ascending(rz)):
        return topology.winding_pair(
            yarn, topology.sample_warps(yarn, topology.warp_line(left), topology.warp_line(right))
        )
    z, interp = yarn[:, 2], topology.interp
    dx = np.array((interp(z, lz, left[:, 0]), interp(z, rz, right[:, 0])))  # (2, N): both warps' rows at once
    dy = np.array((interp(z, lz, left[:, 1]), interp(z, rz, right[:, 1])))
    np.subtract(yarn[:, 0], dx, out=dx)
    np.subtract(yarn[:, 1], dy, out=dy)
    return topology.turns_pair(dx, dy)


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
    w0, w1 = _substep_weights(substeps)
    pts = np.empty(((len(seg) - 1) * substeps + 1, 3))
    pts[:-1] = (seg[:-1, None, :] * w0 + seg[1:, None, :] * w1).reshape(-1, 3)
    pts[-1] = seg[-1]
    gaps = []
    for w in (left, right):
        dx = pts[:, 0] - topology.warp_x(w, pts[:, 2])
        sx = np.sign(dx)
        k = (sx[:-1] != sx[1:]).nonzero()[0]
        if k.size == 0:
            continue
        j = np.where(np.abs(dx[k]) < np.abs(dx[k + 1]), k, k + 1)  # the substep point nearer the warp line
        wy = topology.warp_y(w, pts[j, 2])
        gaps.extend((np.hypot(dx[j], pts[j, 1] - wy) - yarn_radius - warp_radius).tolist())
    if not gaps:
        return float("nan")
    return max(0.0, max(gaps))


@functools.cache
def _substep_weights(substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Broadcast weights of a segment's start and end point at ``substeps`` evenly spaced fractions."""
    t = np.linspace(0.0, 1.0, substeps, endpoint=False)
    return (1 - t)[None, :, None], t[None, :, None]
