"""Topology of a pile yarn around two target warps (pure numpy).

Frame: warps run roughly along +z, the warp sheet is the plane y = 0, the
weaver and the pile face are at -y (front), +x is the weaver's right. A yarn is
an (N, 3) polyline ordered from end 0 ("tail 0") to end 1; a warp is an (M, 3)
polyline (M >= 2, any z order). Yarn points are always compared with the warp
at the *same z* (warp x(z), y(z) linearly interpolated, clamped to its ends).

Winding: ``winding_turns`` sums the wrapped increments of atan2(dy, dx) of the
yarn relative to the warp, so +1 is one counter-clockwise turn seen from +z.
For the ideal symmetric knot traced tail 0 -> tail 1 (back through the gap,
left behind L, right in front of both, behind R leftwards, forward through the
gap) this gives (+1, +1); reversing the yarn gives (-1, -1).

Crossing word: project onto the xz warp plane and walk the yarn. Each time
the sign of yarn_x - warp_x(z) changes (0 counts as positive) a crossing
``<warp>-<side><direction>`` is emitted: warp "L"/"R", side "over" when the
yarn is in front of the warp there (yarn y < warp y) else "under", direction
"→" when x increases (yarn moves right), "←" otherwise. Crossings are ordered
along the yarn. The reduced word cancels adjacent pairs on the same warp with
the same side and opposite directions (a wiggle back across a warp).

Reading the yarn the other way reverses the word and flips every direction
(``reverse_word``); mirroring x -> -x swaps L/R and flips every direction
(``mirror_word``). The knots' words live in :mod:`knotenv.knots.catalog`; :mod:`knotenv.knots.classify`
names the class. The built-in classes (on the reduced word):

* symmetric (Ghiordes): ``L-under←, L-over→, R-over→, R-under←`` or its
  reverse ``R-under→, R-over←, L-over←, L-under→``; both tails between warps.
* asymmetric (Persian): ``L-under←, L-over→, R-under→``, its mirror
  ``R-under→, R-over←, L-under←`` and the reverses of both; exactly one tail
  between the warps.
* none: anything else (drape, U behind both, hook on one warp, empty, ...).

Loose tails: ``classify``/``analyze`` first cut each tail where it comes out of
the knot (the last point, walking in from the end, within ``TAIL_CLEARANCE`` of a
warp's plane; tails further in front are loose pile, not interlaced), so a
free end flopping across the front of a warp does not change the class.

Note: the tail positions are implied by the word (each crossing flips the
side of one warp), so the tail test only matters in degenerate cases such as
a tail lying exactly on a warp line.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

try:  # the compiled function np.interp calls for real data, after its Python-level checks
    from numpy._core.multiarray import interp as _compiled_interp
except ImportError:  # numpy < 2
    from numpy.core.multiarray import interp as _compiled_interp


def interp(x, xp, fp) -> np.ndarray:
    """``np.interp(x, xp, fp)`` for real ``fp`` without its Python wrapper: the same compiled call, the same bits
    (a knot observation samples the warps a dozen times, and the env's wraps four times every step)."""
    return _compiled_interp(x, xp, fp, None, None)


RIGHTWARD, LEFTWARD = "→", "←"
_FLIP = {RIGHTWARD: LEFTWARD, LEFTWARD: RIGHTWARD}
_SWAP = {"L": "R", "R": "L"}


class Crossing(NamedTuple):
    """One crossing of the yarn over/under a warp in the front projection."""

    warp: str  # "L" or "R"
    side: str  # "over" (yarn in front, -y) or "under" (yarn behind)
    direction: str  # "→" (x increasing) or "←"

    def __str__(self) -> str:
        return f"{self.warp}-{self.side}{self.direction}"

    @classmethod
    def parse(cls, text: str) -> Crossing:
        """Inverse of ``str``: ``Crossing.parse("L-under←")``."""
        text = text.strip()
        warp, _, rest = text.partition("-")
        c = cls(warp, rest[:-1], rest[-1:])
        if warp not in _SWAP or c.side not in ("over", "under") or c.direction not in _FLIP:
            raise ValueError(f"crossing {text!r} must look like 'L-under←' (warp L|R, side over|under, → or ←)")
        return c


def parse_word(text: str) -> list[Crossing]:
    """Parse ``"L-under←, L-over→"`` into a list of crossings."""
    return [Crossing.parse(s) for s in text.split(",") if s.strip()]


def word_str(word: Iterable[Crossing]) -> str:
    """Render a word as ``"L-under←, L-over→, ..."``."""
    return ", ".join(str(c) for c in word)


def reverse_word(word: Sequence[Crossing]) -> list[Crossing]:
    """The word of the same yarn traversed from the other end."""
    return [Crossing(c.warp, c.side, _FLIP[c.direction]) for c in reversed(word)]


def mirror_word(word: Sequence[Crossing]) -> list[Crossing]:
    """The word of the yarn mirrored x -> -x (L and R swap roles)."""
    return [Crossing(_SWAP[c.warp], c.side, _FLIP[c.direction]) for c in word]


def reduce_word(word: Iterable[Crossing]) -> list[Crossing]:
    """Cancel adjacent same-warp, same-side, opposite-direction pairs."""
    out: list[Crossing] = []
    for c in word:
        if out and out[-1] == Crossing(c.warp, c.side, _FLIP[c.direction]):
            out.pop()
        else:
            out.append(c)
    return out


def _points(a: np.ndarray) -> np.ndarray:
    p = np.asarray(a, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"expected an (N, 3) polyline, got shape {p.shape}")
    return p


def ascending(z: np.ndarray) -> bool:
    """``(z[1:] >= z[:-1]).all()`` for a short 1-D array (a warp's handful of heights), as Python floats: 0.3 µs
    instead of 1.2 (the env asks every step). With a NaN the two may differ, but then the state is unstable."""
    zl = z.tolist()
    return zl == sorted(zl)


class WarpLine(NamedTuple):
    """A warp centre-line sorted by height, ready for :func:`warp_xy` (from :func:`warp_line`)."""

    z: np.ndarray
    x: np.ndarray
    y: np.ndarray


def warp_line(warp) -> WarpLine:
    """An (M, 3) warp polyline as a :class:`WarpLine`; a WarpLine is returned as it is.

    Every function here takes either. One knot observation reads each warp a dozen times, so the
    entry points convert once and pass the line on.
    """
    if isinstance(warp, WarpLine):
        return warp
    w = _points(warp)
    z = w[:, 2]
    if not ascending(z):  # a simulated warp comes bottom to top already: no sort needed
        w = w[np.argsort(z, kind="stable")]
    x, y, z = w.T.copy()  # one copy, three contiguous rows
    return WarpLine(z, x, y)


def warp_xy(warp, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Warp x(z), y(z) at the given heights (linear, clamped to the ends)."""
    w = warp if type(warp) is WarpLine else warp_line(warp)  # (most callers pass a line: no call)
    return interp(z, w.z, w.x), interp(z, w.z, w.y)


class WarpSamples(NamedTuple):
    """Both target warps' x and y at the heights of one yarn's points (from :func:`sample_warps`).

    One knot observation compares the yarn with each warp half a dozen times; the functions below take
    ``at=`` these samples of the same yarn instead of interpolating each warp again (same numbers).
    """

    lx: np.ndarray
    ly: np.ndarray
    rx: np.ndarray
    ry: np.ndarray


def sample_warps(yarn: np.ndarray, left_warp, right_warp) -> WarpSamples:
    z = _points(yarn)[:, 2]
    (lx, ly), (rx, ry) = warp_xy(left_warp, z), warp_xy(right_warp, z)
    return WarpSamples(lx, ly, rx, ry)


def warp_x(warp, z: np.ndarray) -> np.ndarray:
    """Warp x(z) alone (the x of :func:`warp_xy`)."""
    w = warp if type(warp) is WarpLine else warp_line(warp)
    return interp(z, w.z, w.x)


def warp_y(warp, z: np.ndarray) -> np.ndarray:
    """Warp y(z) alone (the y of :func:`warp_xy`)."""
    w = warp if type(warp) is WarpLine else warp_line(warp)
    return interp(z, w.z, w.y)


def winding_pair(curve: np.ndarray, at: WarpSamples) -> tuple[float, float]:
    """:func:`winding_turns` of an open ``curve`` about both warps at once, from their samples ``at`` (same
    numbers; one knot observation needs both, and one pass costs half as much)."""
    c = _points(curve)
    if len(c) < 2:
        return 0.0, 0.0
    n = len(at.lx)  # (both warps' samples as rows: concatenate, without np.stack's Python)
    return turns_pair(
        c[:, 0] - np.concatenate((at.lx, at.rx)).reshape(2, n), c[:, 1] - np.concatenate((at.ly, at.ry)).reshape(2, n)
    )


_TURN = 2.0 * np.pi


def turns_pair(dx: np.ndarray, dy: np.ndarray) -> tuple[float, float]:
    """Signed turns of (2, N) offsets ``dx``, ``dy`` of a curve from two warps (overwritten: no temporaries)."""
    ang = np.arctan2(dy, dx, out=dx)
    da = ang[:, 1:] - ang[:, :-1]  # (np.diff's own arithmetic)
    da += np.pi
    np.remainder(da, 2.0 * np.pi, out=da)
    da -= np.pi
    left, right = np.add.reduce(da, axis=1).tolist()  # (ndarray.sum's reduction)
    return left / _TURN, right / _TURN  # (a float division: numpy's bits)


def winding_turns(curve: np.ndarray, warp: np.ndarray, closed: bool = False, *, xy=None) -> float:
    """Signed turns of ``curve`` around ``warp`` (CCW seen from +z positive). ``xy``: the warp's (x, y) at the
    curve's points, if known (open curves only)."""
    c = _points(curve)
    if closed:
        c = np.vstack([c, c[:1]])
    if len(c) < 2:
        return 0.0
    wx, wy = xy if xy is not None and not closed else warp_xy(warp, c[:, 2])
    ang = np.arctan2(c[:, 1] - wy, c[:, 0] - wx)
    da = (np.diff(ang) + np.pi) % (2.0 * np.pi) - np.pi
    return float(da.sum() / (2.0 * np.pi))


TAIL_CLEARANCE = 2e-3  # m; a crossing this far in front of the warp, on a loose tail, is not interlaced


def tail_span(
    yarn: np.ndarray, left_warp, right_warp, clearance: float | None, *, at: WarpSamples | None = None
) -> tuple[int, int]:
    """Indices (first, last) of the yarn part that is in the knot: tails beyond it lie loose in front.

    Walking in from each end, the tail "comes out" of the knot at the first point that is
    within ``clearance`` of either target warp's plane in y (or behind it).
    """
    n = len(yarn)
    if clearance is None:
        return 0, n - 1
    near = np.zeros(n, dtype=bool)
    wys = (warp_y(left_warp, yarn[:, 2]), warp_y(right_warp, yarn[:, 2])) if at is None else (at.ly, at.ry)
    for wy in wys:
        near |= yarn[:, 1] > wy - clearance
    idx = near.nonzero()[0]
    if idx.size == 0:
        return 0, n - 1
    return int(idx[0]), int(idx[-1])


def crossings(
    yarn: np.ndarray,
    left_warp: np.ndarray,
    right_warp: np.ndarray,
    reduce: bool = True,
    tail_clearance: float | None = None,
    *,
    span: tuple[int, int] | None = None,
    at: WarpSamples | None = None,
) -> list[Crossing]:
    """Crossing word of ``yarn`` with the two warps in the front projection.

    With ``tail_clearance`` set, the loose tails (the parts beyond where each tail comes
    out of the knot, all further than ``tail_clearance`` in front of the warps) are left
    out: a free end lying across the front of a warp is not interlaced with it. ``span``: that part's
    :func:`tail_span`, when the caller has it already; ``at``: the warps sampled at this yarn's points.
    """
    y = _points(yarn)
    left_warp, right_warp = warp_line(left_warp), warp_line(right_warp)
    a, b = span or tail_span(y, left_warp, right_warp, tail_clearance, at=at)
    y = y[a : b + 1]
    keys: list[np.ndarray] = []
    items: list[Crossing] = []
    for name, warp, wx in _warps_x(left_warp, right_warp, y, at, a, b):
        d = y[:, 0] - wx
        pos = d >= 0.0  # a point exactly on the warp line counts as right of it
        idx = (pos[:-1] != pos[1:]).nonzero()[0]
        if idx.size == 0:
            continue
        t = d[idx] / (d[idx] - d[idx + 1])
        p = y[idx] + t[:, None] * (y[idx + 1] - y[idx])
        for front, right in zip(p[:, 1] < warp_y(warp, p[:, 2]), pos[idx + 1], strict=True):
            side = "over" if front else "under"
            items.append(Crossing(name, side, RIGHTWARD if right else LEFTWARD))
        keys.append(idx + t)
    if not items:
        return []
    order = np.argsort(np.concatenate(keys), kind="stable")
    word = [items[i] for i in order]
    return reduce_word(word) if reduce else word


def knot_span(
    yarn: np.ndarray,
    left_warp,
    right_warp,
    tail_clearance: float | None = TAIL_CLEARANCE,
    *,
    span: tuple[int, int] | None = None,
    at: WarpSamples | None = None,
) -> tuple[int, int]:
    """Index range (first, last) of the yarn points that are interlaced with the warps.

    From the segment of the first crossing to the segment after the last one, within
    the part of the yarn that is not loose tail (``span``, its :func:`tail_span` if known). ``(0, N-1)``
    when there is no crossing.
    """
    y = _points(yarn)
    left_warp, right_warp = warp_line(left_warp), warp_line(right_warp)
    a, b = span or tail_span(y, left_warp, right_warp, tail_clearance, at=at)
    seg = y[a : b + 1]
    idx = []
    for _, _, wx in _warps_x(left_warp, right_warp, seg, at, a, b):
        pos = seg[:, 0] - wx >= 0.0
        idx.extend((pos[:-1] != pos[1:]).nonzero()[0].tolist())
    if not idx:
        return 0, len(y) - 1
    return a + min(idx), min(len(y) - 1, a + max(idx) + 1)


def n_tails_between(
    yarn: np.ndarray,
    left_warp,
    right_warp,
    tail_clearance: float | None = None,
    *,
    span: tuple[int, int] | None = None,
    at: WarpSamples | None = None,
) -> int:
    y = _points(yarn)
    left_warp, right_warp = warp_line(left_warp), warp_line(right_warp)
    a, b = span or tail_span(y, left_warp, right_warp, tail_clearance, at=at)
    ends = y[[a, b]]
    if at is None:
        lx, rx = warp_x(left_warp, ends[:, 2]), warp_x(right_warp, ends[:, 2])
    else:
        lx, rx = at.lx[[a, b]], at.rx[[a, b]]
    return int(np.count_nonzero((ends[:, 0] > lx) & (ends[:, 0] < rx)))


def tails_between(yarn: np.ndarray, left_warp, right_warp, tail_clearance: float | None = TAIL_CLEARANCE) -> bool:
    """Both tails come out strictly between the warps in x (at their z)."""
    return n_tails_between(yarn, left_warp, right_warp, tail_clearance) == 2


def _warps_x(left_warp, right_warp, seg: np.ndarray, at: WarpSamples | None, a: int, b: int):
    """(name, warp, warp x at ``seg``'s points) for L and R; ``seg`` is the yarn's points ``a..b``."""
    if at is None:
        return (("L", left_warp, warp_x(left_warp, seg[:, 2])), ("R", right_warp, warp_x(right_warp, seg[:, 2])))
    return (("L", left_warp, at.lx[a : b + 1]), ("R", right_warp, at.rx[a : b + 1]))
