"""Graded yarn (``yarn.tail_segments``): longer segments on the free tails, the core's chords unchanged."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from knotenv.config import ConfigError, make_config
from knotenv.sim.simulator import Simulator
from knotenv.sim.yarn import segment_lengths, segment_masses, segment_nodes

GRADED = {"yarn.segments": 20, "yarn.tail_segments": 2, "yarn.core_length": 0.02}


def test_graded_by_default_and_uniform_with_no_tail_segments():
    u = make_config({"yarn.tail_segments": 0}).yarn
    np.testing.assert_array_equal(segment_lengths(u), np.full(u.segments, u.length / u.segments))
    g = make_config().yarn  # both fidelities: GRADED is the default
    assert (g.segments, g.tail_segments, g.core_length) == (20, 2, 0.02)
    lengths = segment_lengths(g)
    assert lengths.shape == (20,) and lengths.sum() == pytest.approx(g.length)
    np.testing.assert_allclose(lengths[2:18], 0.02 / 16)  # the core: 1.25 mm chords
    np.testing.assert_allclose(lengths[[0, 1, 18, 19]], (g.length - 0.02) / 4)  # each tail in two
    nodes = segment_nodes(g)
    assert nodes[0] == pytest.approx(-g.length / 2) and nodes[-1] == pytest.approx(g.length / 2)
    assert nodes[10] == pytest.approx(0.0, abs=1e-15)  # symmetric about the middle


def test_graded_yarn_compiles_to_its_segment_lengths_masses_and_stiffness():
    cfg = make_config(GRADED)
    sim = Simulator(cfg)
    lengths = segment_lengths(cfg.yarn)
    # the presented pile follows the segments: the centre-line's chords are the segment lengths
    pts = sim.yarn_points()
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), lengths, rtol=1e-9)
    m = sim.model
    np.testing.assert_allclose(m.geom_size[sim.yarn_geoms, 1], lengths / 2, rtol=1e-12)
    np.testing.assert_allclose(m.body_mass[sim.yarn_bodies], segment_masses(cfg.yarn), rtol=1e-12)
    # a tail joint is stiffer per radian in proportion to its shorter lever: EI over the mean of the two lengths
    suffixes = ("",) if cfg.yarn.joint_type == "ball" else ("_y", "_z")  # a ball joint, or both hinges of a pair

    def stiffness(i):  # of the joint(s) joining segments i and i + 1
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"yarn/yj{i}{s}") for s in suffixes]
        assert min(ids) >= 0
        return m.jnt_stiffness[ids]

    ei = cfg.yarn.bending_stiffness
    assert stiffness(0) == pytest.approx(ei / lengths[0])  # tail, tail
    assert stiffness(5) == pytest.approx(ei / lengths[5])  # core, core
    assert stiffness(1) == pytest.approx(ei / ((lengths[1] + lengths[2]) / 2))  # tail, core
    assert np.allclose(sim.site("yarn/end0"), pts[0]) and np.allclose(sim.site("yarn/end1"), pts[-1])


def test_graded_yarn_steps_and_holds_its_shape():
    sim = Simulator(make_config(GRADED, fidelity="fast"))
    sim.set_ctrl(sim.ctrl_default)
    for _ in range(10):
        assert sim.step()
    lengths = segment_lengths(sim.cfg.yarn)
    np.testing.assert_allclose(np.linalg.norm(np.diff(sim.yarn_points(), axis=0), axis=1), lengths, rtol=1e-6)


def test_the_neighbour_knot_capsules_take_the_segment_lengths():
    cfg = make_config({**GRADED, "fell.neighbour_knot": True})
    sim = Simulator(cfg)
    np.testing.assert_allclose(sim.model.geom_size[sim.neighbour_geoms, 1], segment_lengths(cfg.yarn) / 2)


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"yarn.tail_segments": 9}, r"tail_segments=9 leaves 2 of yarn\.segments=20 for the core; allowed \[1, 8\]"),
        ({"yarn.core_length": 0.03}, r"yarn\.core_length=0\.03 must be shorter than yarn\.length=0\.03"),
        ({"yarn.core_length": 0.029}, r"gives a 0\.25 mm segment; each must be >= 1\.5\*yarn\.radius = 0\.75 mm"),
        ({"yarn.tail_segments": -1}, r"yarn\.tail_segments=-1 is out of range"),
    ],
)
def test_bad_graded_yarn_is_refused_with_the_field_named(over, match):
    with pytest.raises(ConfigError, match=match):
        make_config({**GRADED, **over})


def test_the_core_length_sets_the_core_chords_and_the_tails_take_the_rest():
    a, b = (Simulator(make_config({**GRADED, "yarn.core_length": c})) for c in (0.02, 0.018))
    ha, hb = (s.model.geom_size[s.yarn_geoms, 1] * 2 for s in (a, b))
    assert ha[5] == pytest.approx(0.02 / 16) and hb[5] == pytest.approx(0.018 / 16)
    assert hb[0] > ha[0]  # a shorter core leaves longer tails
    assert ha.sum() == pytest.approx(hb.sum())  # the same pile length
