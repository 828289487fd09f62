"""Name the knot a yarn forms around the target warps: topology (:mod:`knotenv.knots.topology`) against
the catalog's crossing words and tail rules (:mod:`knotenv.knots.catalog`)."""

from __future__ import annotations

import numpy as np

from knotenv.knots import catalog
from knotenv.knots.topology import (
    TAIL_CLEARANCE,
    WarpSamples,
    crossings,
    n_tails_between,
    tail_span,
    warp_line,
    winding_pair,
    winding_turns,
)


def classify(
    yarn: np.ndarray, left_warp: np.ndarray, right_warp: np.ndarray, tail_clearance: float | None = TAIL_CLEARANCE
) -> str:
    """The catalogued knot's name, or ``"none"``."""
    word = crossings(yarn, left_warp, right_warp, tail_clearance=tail_clearance)
    return catalog.class_of(word, n_tails_between(yarn, left_warp, right_warp, tail_clearance))


def analyze(
    yarn: np.ndarray,
    left_warp: np.ndarray,
    right_warp: np.ndarray,
    tail_clearance: float | None = TAIL_CLEARANCE,
    *,
    span: tuple[int, int] | None = None,
    at: WarpSamples | None = None,
) -> dict:
    """Class, reduced word (strings), wraps (L, R) and the tail condition (``span``: the yarn's
    :func:`~knotenv.knots.topology.tail_span` at ``tail_clearance``, if the caller has it; ``at``: the
    warps sampled at the yarn's points, :func:`~knotenv.knots.topology.sample_warps`)."""
    left_warp, right_warp = warp_line(left_warp), warp_line(right_warp)
    span = span or tail_span(yarn, left_warp, right_warp, tail_clearance, at=at)
    word = crossings(yarn, left_warp, right_warp, tail_clearance=tail_clearance, span=span, at=at)
    n_between = n_tails_between(yarn, left_warp, right_warp, tail_clearance, span=span, at=at)
    return {
        "knot_class": catalog.class_of(word, n_between),
        "word": [str(c) for c in word],
        "wraps": (
            (winding_turns(yarn, left_warp), winding_turns(yarn, right_warp)) if at is None else winding_pair(yarn, at)
        ),
        "tails_between": n_between == 2,
    }
