"""Tests for knotenv.knots.topology on synthetic knots around two warps."""

from __future__ import annotations

import time

import numpy as np
import pytest

from knotenv.knots import catalog
from knotenv.knots.classify import analyze, classify
from knotenv.knots.topology import (
    Crossing,
    crossings,
    mirror_word,
    parse_word,
    reduce_word,
    reverse_word,
    tails_between,
    winding_turns,
    word_str,
)

SYM_WORD = "L-under←, L-over→, R-over→, R-under←"
SYM_WORD_REV = "R-under→, R-over←, L-over←, L-under→"
ASYM_WORD = "L-under←, L-over→, R-under→"
ASYM_WORD_REV = "R-under←, L-over←, L-under→"
ASYM_MIRROR_WORD = "R-under→, R-over←, L-under←"
ASYM_MIRROR_WORD_REV = "L-under→, R-over→, R-under←"

TAIL_DIRS = {
    "-y": (0.0, -1.0, 0.0),
    "-z": (0.0, 0.0, -1.0),
    "+z": (0.0, 0.0, 1.0),
    "-y-z": (0.0, -0.7071, -0.7071),
}


# ----------------------------------------------------------------------------
# synthetic geometry
# ----------------------------------------------------------------------------


def warps(pitch: float, m: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Straight vertical warps at x = -+pitch/2, y = 0."""
    z = np.linspace(-5 * pitch, 5 * pitch, m)
    left = np.column_stack([np.full(m, -pitch / 2), np.zeros(m), z])
    right = np.column_stack([np.full(m, pitch / 2), np.zeros(m), z])
    return left, right


def core_pieces(kind: str, p: float, r: float) -> list:
    """Plan-view (xy) path: a start point, then ("line", end) / ("arc", ...)."""
    h = p / 2
    wrap_left = [("line", (0, r)), ("line", (-h, r)), ("arc", -h, 90, 270)]
    if kind == "sym":
        return [(0, -r), *wrap_left, ("line", (h, -r)), ("arc", h, -90, 90)] + [
            ("line", (0, r)),
            ("line", (0, -r)),
        ]
    if kind == "asym":
        return [(0, -r), *wrap_left[:2], ("arc", -h, 90, 360), ("line", (0, r))] + [
            ("line", (h + r, r)),
            ("line", (h + r, -r)),
        ]
    if kind == "skip_right":  # symmetric knot whose right wrap is skipped
        return [(0, -r), *wrap_left, ("line", (h + r, -r))]
    if kind == "hook":  # full turn round the left warp, both tails between
        return [(0, -r), *wrap_left, ("line", (0, -r))]
    if kind == "hook_out":  # hooked over the left warp, ends outside
        return [(0, -r), *wrap_left[:2], ("arc", -h, 90, 180), ("line", (-h - r, -r))]
    if kind == "drape":
        return [(-h - r, -r), ("line", (h + r, -r))]
    if kind == "u_behind":
        return [(-h - r, -r), ("line", (-h - r, r)), ("line", (h + r, r))] + [("line", (h + r, -r))]
    if kind == "far":
        return [(10 * p, -r), ("line", (12 * p, r))]
    raise ValueError(kind)


def build_xy(pieces: list, r: float, step: float) -> np.ndarray:
    pts = [np.array(pieces[0], dtype=float)[None]]
    for piece in pieces[1:]:
        cur = pts[-1][-1]
        if piece[0] == "line":
            end = np.array(piece[1], dtype=float)
            n = max(2, int(np.ceil(np.linalg.norm(end - cur) / step)) + 1)
            seg = cur + np.linspace(0, 1, n)[:, None] * (end - cur)
        else:
            _, cx, a0, a1 = piece
            a = np.deg2rad(np.array([a0, a1], dtype=float))
            n = max(3, int(np.ceil(r * abs(a[1] - a[0]) / step)) + 1)
            ang = np.linspace(a[0], a[1], n)
            seg = np.column_stack([cx + r * np.cos(ang), r * np.sin(ang)])
            assert np.allclose(seg[0], cur)
        pts.append(seg[1:])
    return np.vstack(pts)


def knot(
    kind: str = "sym",
    pitch: float = 2e-3,
    r_frac: float = 0.35,
    tail: str = "-y",
    noise: float = 0.0,
    seed: int = 0,
    n_points: int | None = None,
    mirror: bool = False,
    reverse: bool = False,
) -> np.ndarray:
    """An (N, 3) yarn tied around the warps of ``warps(pitch)``."""
    r = r_frac * pitch
    xy = build_xy(core_pieces(kind, pitch, r), r, step=r / 8)
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    z = 0.3 * pitch * s / s[-1]  # the knot climbs slightly along the yarn
    core = np.column_stack([xy, z])
    d = np.array(TAIL_DIRS[tail])
    ts = np.linspace(0, pitch, 9)[1:, None]
    yarn = np.vstack([(core[0] + ts * d)[::-1], core, core[-1] + ts * d])
    if n_points is not None:  # coarse: resample by arc length
        s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(yarn, axis=0), axis=1))]
        si = np.linspace(0, s[-1], n_points)
        yarn = np.column_stack([np.interp(si, s, yarn[:, k]) for k in range(3)])
    if noise:
        yarn = yarn + np.random.default_rng(seed).normal(0, noise * r, yarn.shape)
    if mirror:
        yarn = yarn * np.array([-1.0, 1.0, 1.0])
    return yarn[::-1].copy() if reverse else yarn


def circle(center, r, n, turns=1.0, z=0.0, ccw=True):
    t = np.linspace(0, 2 * np.pi * turns, n, endpoint=False)
    t = t if ccw else -t
    return np.column_stack([center[0] + r * np.cos(t), center[1] + r * np.sin(t), np.full(n, z)])


# ----------------------------------------------------------------------------
# words
# ----------------------------------------------------------------------------


def test_crossing_str_parse_roundtrip():
    c = Crossing("L", "under", "←")
    assert str(c) == "L-under←"
    assert Crossing.parse("L-under←") == c
    assert word_str(parse_word(SYM_WORD)) == SYM_WORD
    assert word_str([]) == ""


def test_word_tables_match_definitions():
    SYMMETRIC_WORDS = catalog.get("symmetric").word_set
    ASYMMETRIC_WORDS = catalog.get("asymmetric").word_set
    assert word_str(reverse_word(parse_word(SYM_WORD))) == SYM_WORD_REV
    assert word_str(reverse_word(parse_word(ASYM_WORD))) == ASYM_WORD_REV
    assert word_str(mirror_word(parse_word(ASYM_WORD))) == ASYM_MIRROR_WORD
    assert word_str(reverse_word(parse_word(ASYM_MIRROR_WORD))) == ASYM_MIRROR_WORD_REV
    # mirroring the symmetric knot gives the same knot read from the other tail
    assert word_str(mirror_word(parse_word(SYM_WORD))) == SYM_WORD_REV
    assert {word_str(w) for w in SYMMETRIC_WORDS} == {SYM_WORD, SYM_WORD_REV}
    assert {word_str(w) for w in ASYMMETRIC_WORDS} == {
        ASYM_WORD,
        ASYM_WORD_REV,
        ASYM_MIRROR_WORD,
        ASYM_MIRROR_WORD_REV,
    }


def test_reduce_word():
    w = parse_word("L-over→, R-under→, R-under←, L-over←, L-under←")
    assert word_str(reduce_word(w)) == "L-under←"
    keep = parse_word("L-over→, L-under←, R-over→, L-over←")
    assert reduce_word(keep) == keep
    assert reduce_word([]) == []


@pytest.mark.parametrize("reduce", [True, False])
def test_crossings_ideal_symmetric_word(reduce):
    left, right = warps(2e-3)
    yarn = knot("sym")
    assert word_str(crossings(yarn, left, right, reduce=reduce)) == SYM_WORD
    assert word_str(crossings(yarn[::-1], left, right)) == SYM_WORD_REV
    assert word_str(crossings(knot("sym", mirror=True), left, right)) == SYM_WORD_REV


def test_crossings_asymmetric_words():
    left, right = warps(2e-3)
    cases = {
        (False, False): ASYM_WORD,
        (False, True): ASYM_WORD_REV,
        (True, False): ASYM_MIRROR_WORD,
        (True, True): ASYM_MIRROR_WORD_REV,
    }
    for (mirror, reverse), expected in cases.items():
        yarn = knot("asym", mirror=mirror, reverse=reverse)
        assert word_str(crossings(yarn, left, right)) == expected


def test_reduce_cancels_wiggle():
    p, r = 2e-3, 0.7e-3
    left, right = warps(p)
    x = -p / 2 + np.array([-r, 0.2 * r, -0.2 * r, r])
    yarn = np.column_stack([x, np.full(4, -r), np.zeros(4)])
    raw = crossings(yarn, left, right, reduce=False)
    assert word_str(raw) == "L-over→, L-over←, L-over→"
    assert word_str(crossings(yarn, left, right)) == "L-over→"


def test_points_on_warp_line_not_lost_or_doubled():
    left, right = warps(2e-3)
    on = -1e-3  # exactly the left warp's x

    def yarn(xs):
        xs = np.asarray(xs, dtype=float)
        return np.column_stack([xs, np.full(len(xs), -1e-4), np.zeros(len(xs))])

    assert len(crossings(yarn([on - 1e-4, on, on + 1e-4]), left, right)) == 1
    assert len(crossings(yarn([on + 1e-4, on, on - 1e-4]), left, right)) == 1
    assert len(crossings(yarn([on + 1e-4, on, on, on - 1e-4]), left, right)) == 1
    assert crossings(yarn([on - 1e-4, on, on - 1e-4]), left, right) == []  # touch


def test_same_segment_crossings_ordered_by_parameter():
    left, right = warps(2e-3)
    yarn = np.array([[-3e-3, -1e-4, 0.0], [3e-3, -1e-4, 0.0]])
    assert word_str(crossings(yarn, left, right)) == "L-over→, R-over→"
    assert word_str(crossings(yarn[::-1], left, right)) == "R-over←, L-over←"


# ----------------------------------------------------------------------------
# classification
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("n_points", [None, 24])
def test_classify_ideal(n_points):
    left, right = warps(2e-3)
    for mirror in (False, True):
        for reverse in (False, True):
            kw = {"n_points": n_points, "mirror": mirror, "reverse": reverse}
            assert classify(knot("sym", **kw), left, right) == "symmetric"
            assert classify(knot("asym", **kw), left, right) == "asymmetric"


@pytest.mark.parametrize("pitch", [0.63e-3, 1.5e-3, 5e-3])
@pytest.mark.parametrize("r_frac", [0.25, 0.35, 0.45])
@pytest.mark.parametrize("tail", list(TAIL_DIRS))
def test_classify_robust(pitch, r_frac, tail):
    left, right = warps(pitch, m=7)
    expected = {"sym": "symmetric", "asym": "asymmetric"}
    for kind, cls in expected.items():
        for mirror in (False, True):
            for seed in range(3):
                for reverse in (False, True):
                    yarn = knot(kind, pitch, r_frac, tail, 0.05, seed, None, mirror)
                    yarn = yarn[::-1] if reverse else yarn
                    assert classify(yarn, left, right) == cls, (kind, mirror, seed)
            coarse = knot(kind, pitch, r_frac, tail, 0.0, 0, 24, mirror)
            assert classify(coarse, left, right) == cls
            assert classify(coarse[::-1], left, right) == cls


def _displace(pitch):
    """Warps with a kink in x and pulled forward to y = -3 mm at knot height."""
    zk, zc = 0.1 * pitch, 0.15 * pitch
    zs = np.unique(np.r_[np.linspace(-5, 5, 21) * pitch, zk, zc, zc + 3 * pitch])
    fx = 0.4 * np.maximum(zs - zk, 0.0)
    gy = -3e-3 * np.maximum(0.0, 1 - np.abs(zs - zc) / (3 * pitch))
    left = np.column_stack([-pitch / 2 + fx, gy, zs])
    right = np.column_stack([pitch / 2 + fx, gy, zs])

    def move(yarn):
        z = yarn[:, 2]
        return yarn + np.column_stack([np.interp(z, zs, fx), np.interp(z, zs, gy), 0 * z])

    return left, right, move


@pytest.mark.parametrize("pitch", [0.63e-3, 2e-3])
def test_classify_displaced_warps(pitch):
    left, right, move = _displace(pitch)
    for tail in ("-y", "-z", "+z"):
        for kind, cls in (("sym", "symmetric"), ("asym", "asymmetric")):
            for mirror in (False, True):
                yarn = move(knot(kind, pitch, 0.35, tail, 0.05, 1, None, mirror))
                assert classify(yarn, left, right) == cls
                assert classify(yarn[::-1], left, right) == cls
                # warp point order (z decreasing) does not matter
                assert classify(yarn, left[::-1], right[::-1]) == cls
    # an undisplaced yarn is not knotted around the displaced warps
    assert classify(knot("sym", pitch), left, right) == "none"


def test_classify_individually_tilted_warp():
    pitch = 2e-3
    left, right = warps(pitch, m=5)
    left[:, 0] += 0.1 * 0.35 * pitch * left[:, 2] / left[:, 2].max()
    right[2, 1] -= 0.2e-3  # a kink in y on the other warp
    assert classify(knot("sym", pitch), left, right) == "symmetric"
    assert classify(knot("asym", pitch, mirror=True), left, right) == "asymmetric"


@pytest.mark.parametrize("kind", ["drape", "u_behind", "hook", "hook_out", "far", "skip_right"])
@pytest.mark.parametrize("reverse", [False, True])
def test_negative_cases(kind, reverse):
    left, right = warps(2e-3)
    for tail in ("-y", "-z"):
        for noise in (0.0, 0.05):
            yarn = knot(kind, tail=tail, noise=noise, reverse=reverse)
            assert classify(yarn, left, right) == "none", word_str(crossings(yarn, left, right))
    assert crossings(knot("far"), left, right) == []


def test_tails_between_and_tail_requirement():
    pitch = 2e-3
    left, right = warps(pitch)
    sym = knot("sym", pitch)
    assert tails_between(sym, left, right)
    assert not tails_between(knot("asym", pitch), left, right)
    # a tail lying exactly on the left warp line: the word is still the
    # symmetric one, but the tail is not strictly between the warps
    bad = sym.copy()
    bad[0, 0] = -pitch / 2
    assert word_str(crossings(bad, left, right)) == SYM_WORD
    assert not tails_between(bad, left, right, tail_clearance=None)
    assert classify(bad, left, right, tail_clearance=None) == "none"


def test_loose_tail_flopping_across_a_warp_in_front_keeps_the_class():
    """A free end far in front of the warps that swings across one is not interlaced."""
    pitch = 2.5e-3
    left, right = warps(pitch)
    sym = knot("sym", pitch, tail="-y")
    flop = sym.copy()
    # swing the last points of tail 0 (all far in front) out past the left warp
    far = np.flatnonzero(flop[:, 1] < -3e-3)
    head = far[far < len(flop) // 2]
    assert head.size >= 2
    flop[head[: max(1, head.size // 2)], 0] = -2 * pitch
    assert classify(flop, left, right, tail_clearance=None) == "none"
    assert classify(flop, left, right) == "symmetric"


def test_analyze():
    left, right = warps(2e-3)
    out = analyze(knot("sym"), left, right)
    assert set(out) == {"knot_class", "word", "wraps", "tails_between"}
    assert out["knot_class"] == "symmetric"
    assert out["word"] == SYM_WORD.split(", ")
    assert isinstance(out["wraps"], tuple) and len(out["wraps"]) == 2
    assert out["tails_between"] is True
    out = analyze(knot("drape"), left, right)
    assert out["knot_class"] == "none"
    assert out["word"] == ["L-over→", "R-over→"]


def test_speed():
    left, right = warps(2e-3, m=20)
    yarn = knot("sym", n_points=64, noise=0.05)
    analyze(yarn, left, right)
    t0 = time.perf_counter()
    for _ in range(200):
        analyze(yarn, left, right)
    assert (time.perf_counter() - t0) / 200 < 2e-3


# ----------------------------------------------------------------------------
# winding
# ----------------------------------------------------------------------------


def test_winding_circles():
    left, _ = warps(2e-3)
    c = (-1e-3, 0.0)
    ccw = circle(c, 5e-4, 40)
    assert winding_turns(ccw, left, closed=True) == pytest.approx(1.0, abs=1e-9)
    assert winding_turns(np.vstack([ccw, ccw[:1]]), left) == pytest.approx(1.0)
    assert winding_turns(ccw, left) == pytest.approx(39 / 40)
    cw = circle(c, 5e-4, 40, ccw=False)
    assert winding_turns(cw, left, closed=True) == pytest.approx(-1.0, abs=1e-9)
    away = circle((2e-3, 0.0), 5e-4, 40)
    assert winding_turns(away, left, closed=True) == pytest.approx(0.0, abs=1e-9)
    two = circle(c, 5e-4, 80, turns=2)
    assert winding_turns(two, left, closed=True) == pytest.approx(2.0, abs=1e-9)


def test_winding_warp_resolution_and_tilt():
    left2, _ = warps(2e-3, m=2)
    left20, _ = warps(2e-3, m=20)
    helix = circle((-1e-3, 0.0), 5e-4, 50, turns=1.5)
    helix[:, 2] = np.linspace(-2e-3, 2e-3, 50)
    a, b = winding_turns(helix, left2), winding_turns(helix, left20)
    assert a == pytest.approx(b, abs=1e-12)
    # a tilted warp: the helix follows it, so the winding is unchanged
    tilted = left20 + np.column_stack([0.5 * left20[:, 2], 0 * left20[:, :2]])
    moved = helix + np.column_stack([0.5 * helix[:, 2], 0 * helix[:, :2]])
    assert winding_turns(moved, tilted) == pytest.approx(a, abs=1e-12)


@pytest.mark.parametrize("n_points", [None, 24])
def test_winding_symmetric_knot(n_points):
    left, right = warps(2e-3)
    yarn = knot("sym", n_points=n_points)
    wl, wr = analyze(yarn, left, right)["wraps"]
    # tail 0 -> tail 1: +1 turn CCW (seen from +z) round each warp
    assert wl > 0 and wr > 0
    assert abs(wl - 1) < 0.35 and abs(wr - 1) < 0.35
    rl, rr = winding_turns(yarn[::-1], left), winding_turns(yarn[::-1], right)
    assert rl == pytest.approx(-wl) and rr == pytest.approx(-wr)


def test_a_prepared_warp_line_and_a_shared_tail_span_change_no_answer():
    """The env converts each warp once (warp_line) and shares one tail_span; the answers are the same."""
    from knotenv.knots.topology import TAIL_CLEARANCE, crossings, knot_span, n_tails_between, tail_span, warp_line

    rng = np.random.default_rng(3)
    left, right = warps(2e-3, m=7)
    left[:, :2] += 1e-4 * rng.standard_normal((7, 2))  # bent warps, given top to bottom
    left, right = left[::-1], right[::-1]
    lines = warp_line(left), warp_line(right)
    assert np.all(np.diff(lines[0].z) > 0)
    # a warp given bottom to top (as the simulator reads it) skips the sort: the same line
    assert all(np.array_equal(a, b) for a, b in zip(warp_line(left[::-1]), lines[0], strict=True))
    for kind in ("sym", "asym", "drape"):
        yarn = knot(kind, n_points=48, noise=0.05)
        span = tail_span(yarn, left, right, TAIL_CLEARANCE)
        assert crossings(yarn, *lines, tail_clearance=TAIL_CLEARANCE, span=span) == crossings(
            yarn, left, right, tail_clearance=TAIL_CLEARANCE
        )
        assert knot_span(yarn, *lines, span=span) == knot_span(yarn, left, right)
        assert n_tails_between(yarn, *lines, TAIL_CLEARANCE, span=span) == n_tails_between(
            yarn, left, right, TAIL_CLEARANCE
        )
        assert analyze(yarn, *lines, span=span) == analyze(yarn, left, right)


def test_warps_sampled_once_at_the_yarn_points_change_no_answer():
    """The env samples each warp once at the yarn's points (sample_warps) and passes them on: same answers."""
    from knotenv.knots.state import knot_points
    from knotenv.knots.topology import (
        TAIL_CLEARANCE,
        crossings,
        knot_span,
        n_tails_between,
        sample_warps,
        tail_span,
        warp_line,
    )

    rng = np.random.default_rng(4)
    left, right = warps(2e-3, m=7)
    left[:, :2] += 1e-4 * rng.standard_normal((7, 2))
    lines = warp_line(left), warp_line(right)
    for kind in ("sym", "asym", "drape"):
        yarn = knot(kind, n_points=48, noise=0.05)
        at = sample_warps(yarn, *lines)
        span = tail_span(yarn, *lines, TAIL_CLEARANCE)
        assert tail_span(yarn, *lines, TAIL_CLEARANCE, at=at) == span
        assert crossings(yarn, *lines, tail_clearance=TAIL_CLEARANCE, at=at) == crossings(
            yarn, *lines, tail_clearance=TAIL_CLEARANCE
        )
        assert knot_span(yarn, *lines, at=at) == knot_span(yarn, *lines)
        assert n_tails_between(yarn, *lines, TAIL_CLEARANCE, at=at) == n_tails_between(yarn, *lines, TAIL_CLEARANCE)
        assert analyze(yarn, *lines, at=at) == analyze(yarn, *lines)
        assert winding_turns(yarn, lines[0], xy=(at.lx, at.ly)) == winding_turns(yarn, lines[0])
        i0, i1 = knot_span(yarn, *lines)
        s = slice(i0, i1 + 1)
        xy = ((at.lx[s], at.ly[s]), (at.rx[s], at.ry[s]))
        assert np.array_equal(knot_points(yarn[s], *lines, 2.5e-3, xy=xy), knot_points(yarn[s], *lines, 2.5e-3))
