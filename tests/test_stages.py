"""The task ladder's stages and predicates (pure: hand-made yarns and knot states, no simulation)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from knotenv.config import KnotEnvConfig
from knotenv.knots import catalog, stages
from knotenv.knots.catalog import KnotSpec
from knotenv.knots.state import KnotState, observe_knot
from knotenv.knots.topology import mirror_word, parse_word
from tests.knot_poses import ghiordes, persian

PITCH = 2.5e-3
LEFT = np.array([[-PITCH / 2, 0.0, -0.01], [-PITCH / 2, 0.0, 0.03]])
RIGHT = np.array([[PITCH / 2, 0.0, -0.01], [PITCH / 2, 0.0, 0.03]])
SYM = catalog.get("symmetric")
ASYM = catalog.get("asymmetric")
GOOD = {"max_gap": 3e-4, "seated_height": 4e-3}


def _state(knot_class="none", word=(), wraps=(0.25, 0.25), height=0.006) -> KnotState:
    return KnotState(knot_class, tuple(word), tuple(wraps), False, np.zeros(3), height)


def test_ladders_come_from_the_catalog_words():
    assert stages.stage_names("symmetric") == ("wrap_first", "wrap_second", "tails_out", "tight", "seated", "holds")
    assert stages.stage_names(ASYM) == ("wrap_first", "pass_second", "tails_out", "tight", "seated", "holds")
    # a knot whose word wraps one warp only and never crosses the other gets a shorter ladder
    hook = KnotSpec("hook", "hook", "knotenv/Hook-v0", ("L-under←, L-over→",), 0, "m:C")
    catalog.add(hook)
    try:
        assert stages.stage_names(hook) == ("wrap_first", *stages.FINAL_STAGES)
        assert "pass_second" in stages.all_stage_names()
    finally:
        catalog.remove("hook")


def test_half_turns_follow_the_winding_sign():
    # the ideal symmetric knot winds (+1, +1) read from tail 0 (knotenv.knots.topology): its crossings agree
    word = parse_word(SYM.words[0])
    for w in ("L", "R"):
        assert sum(stages.half_turn(str(c)) for c in word if c.warp == w) == 1.0
    assert stages.half_turn("R-under→") == -0.5 and stages.half_turn("L-over←") == -0.5


def test_the_presented_pile_reaches_no_stage():
    p = stages.predicates(SYM, _state(word=("L-over→", "R-over→")), gap=None, verified=False, **GOOD)
    assert not any(p.values()) and stages.highest(p) == 0


@pytest.mark.parametrize(
    "wraps, done",
    [((1.0, 0.3), 1), ((0.3, 1.05), 1), ((1.0, 1.05), 2), ((0.76, 0.75), 0), ((-1.0, -1.0), 2), ((1.0, -1.0), 1)],
)
def test_wraps_count_in_the_knots_sense(wraps, done):
    """Each wrapped warp counts once it winds >= WRAP_TURNS turns; the reversed reading (-, -) is the same knot,
    a mixed sense (+, -) is not both wraps of one orientation."""
    assert stages.warps_done(SYM, ("L-over→", "R-over→"), wraps) == done
    p = stages.predicates(SYM, _state(wraps=wraps), gap=None, verified=False, **GOOD)
    assert [p["wrap_first"], p["wrap_second"]] == [done >= 1, done >= 2]


def test_the_persian_pass_needs_its_crossing_after_the_wrap():
    assert stages.warps_done(ASYM, ("L-over→",), (1.0, -0.1)) == 1  # wrapped the left warp
    assert stages.warps_done(ASYM, ("L-over→", "R-under→"), (1.0, -0.2)) == 2  # and passed behind the right
    assert stages.warps_done(ASYM, ("L-over→", "R-over→"), (1.0, -0.2)) == 1  # in front of it: not the knot's pass
    assert stages.warps_done(ASYM, ("L-over→", "R-under→"), (0.5, -0.2)) == 0  # the pass alone does not count
    # the mirror image wraps the right warp (clockwise) and passes behind the left
    mirror = [str(c) for c in mirror_word(parse_word(ASYM.words[0]))]
    assert stages.warps_done(ASYM, mirror, (0.2, -1.0)) == 2


@pytest.mark.parametrize("pose, spec", [(ghiordes, SYM), (persian, ASYM)])
def test_a_tied_knot_passes_the_stages_up_to_its_pull_test(pose, spec):
    cfg = KnotEnvConfig()
    cfg.yarn.length, cfg.yarn.segments, cfg.warp.pitch = 0.03, 40, PITCH
    yarn = pose(cfg)
    k = observe_knot(yarn, LEFT, RIGHT, 0.0, 2.5e-3)
    assert k.knot_class == spec.name
    p = stages.predicates(spec, k, gap=1e-4, verified=False, **GOOD)
    assert p == {**dict.fromkeys(stages.stage_names(spec)[:-1], True), "holds": False}
    # each later predicate can fail on its own condition
    loose = stages.predicates(spec, k, gap=5e-4, verified=False, **GOOD)
    assert loose["tails_out"] and not loose["tight"] and not loose["seated"]
    high = stages.predicates(spec, dataclasses.replace(k, height=0.01), gap=1e-4, verified=False, **GOOD)
    assert high["tight"] and not high["seated"]
    assert not stages.predicates(spec, k, gap=float("nan"), verified=False, **GOOD)["tight"]
    other = stages.predicates(spec, dataclasses.replace(k, knot_class="none"), gap=1e-4, verified=False, **GOOD)
    assert not other["tails_out"]
    assert all(stages.predicates(spec, k, gap=None, verified=True, **GOOD).values())


def test_stage_index_names_the_choices():
    assert stages.stage_index(SYM, "tight") == 3 and stages.stage_index(SYM, 0) == 0
    with pytest.raises(ValueError, match="wrap_first"):
        stages.stage_index(SYM, "pass_second")
    with pytest.raises(ValueError, match="out of range"):
        stages.stage_index(SYM, 6)
    assert stages.stage_label(SYM, 0) == "none" and stages.stage_label(SYM, 6) == "holds"
