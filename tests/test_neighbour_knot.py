"""The previous knot of the row stays on its warps as static yarn (issue #13): geometry, contacts, env API."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.config import make_config
from knotenv.policies.scripted import SymmetricKnotPolicy
from knotenv.sim import neighbour_knot as nk
from knotenv.sim.common import FINGER, PUSHER, SPREADER, YARN
from knotenv.sim.simulator import Simulator

ON = {"fell.neighbour_knot": True}
# Exact Coulomb friction throughout on the ball-joint yarn: standard's earlier model (docs/explanation/loom.md)
EXACT_BALL = {"yarn.joint_type": "ball", "sim.noslip_phase": "always"}


def _sim(**over):
    return Simulator(make_config({**ON, **over}, fidelity="fast"))


def _mocap(sim):
    return sim.model.body_mocapid[sim.model.geom_bodyid[sim.neighbour_geoms]]


def _carpet_contacts(sim) -> set[str]:
    """Names of the geoms touching the neighbour knot now (after a collision pass)."""
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    ids = set(sim.neighbour_geoms.tolist())
    out = set()
    for c in d.contact[: d.ncon]:
        if c.geom1 in ids or c.geom2 in ids:
            other = c.geom2 if c.geom1 in ids else c.geom1
            out.add(m.geom(other).name)
    return out


def test_only_a_scene_built_for_it_has_a_neighbour_knot():
    assert len(Simulator(make_config(fidelity="fast")).neighbour_geoms) == 0
    sim = _sim()
    assert len(sim.neighbour_geoms) == sim.cfg.yarn.segments
    with pytest.raises(ValueError, match="fell.neighbour_knot"):
        nk.place(Simulator(make_config(fidelity="fast")).model, sim.data, None)
    assert np.allclose(sim.model.geom_size[sim.neighbour_geoms, 0], sim.cfg.fell.neighbour_knot_radius)
    assert sim.cfg.fell.neighbour_knot_radius < sim.cfg.yarn.radius  # a beaten knot's yarn is flattened
    thin = _sim(**{"fell.neighbour_knot_radius": 0.3e-3})
    assert np.allclose(thin.model.geom_size[thin.neighbour_geoms, 0], 0.3e-3)
    soft = _sim(
        **{"fell.neighbour_knot_contact.solref": 0.01, "fell.neighbour_knot_contact.solimp": (0.3, 0.9, 6e-4, 0.5, 2.0)}
    )
    g, m = soft.neighbour_geoms, soft.model
    assert np.allclose(m.geom_solref[g], [0.01, 1.0]) and np.allclose(m.geom_solimp[g, :3], [0.3, 0.9, 6e-4])
    assert np.allclose(m.geom_solref[soft.yarn_geoms, 0], soft.cfg.sim.contact.solref)  # the rest stays stiff
    assert np.all(m.geom_priority[g] > m.geom_priority[soft.yarn_geoms])  # its values rule yarn contacts


def test_placed_capsules_lie_on_the_chords_of_the_shape_and_none_parks_them():
    sim = _sim()
    m, d = sim.model, sim.data
    pts = sim.yarn_points() + [0.0, 0.0, 0.01]
    sim.place_neighbour_knot(pts)
    g = sim.neighbour_geoms
    np.testing.assert_allclose(d.geom_xpos[g], (pts[1:] + pts[:-1]) / 2, atol=1e-12)
    chord = pts[1:] - pts[:-1]
    axis = d.geom_xmat[g][:, 2::3]  # each capsule's z axis (third column)
    np.testing.assert_allclose(np.abs(np.sum(axis * chord, 1)), np.linalg.norm(chord, axis=1), rtol=1e-9)
    assert np.all(m.geom_contype[g] == nk.CONTYPE) and np.all(m.geom_rgba[g, 3] > 0)
    sim.place_neighbour_knot(None)
    assert np.all(m.geom_contype[g] == 0) and np.all(m.geom_conaffinity[g] == 0) and np.all(m.geom_rgba[g, 3] == 0)
    np.testing.assert_allclose(d.mocap_pos[_mocap(sim)], [nk.PARKED] * len(g))


@pytest.mark.parametrize("bad", [np.zeros((3, 3)), np.full((21, 3), np.nan), np.zeros((21, 3))])
def test_a_bad_shape_is_refused(bad):
    sim = _sim()
    with pytest.raises(ValueError, match="neighbour knot shape"):
        sim.place_neighbour_knot(bad)


def test_it_touches_yarn_and_tools_but_never_the_warps():
    sim = _sim()
    m = sim.model
    g = sim.neighbour_geoms
    assert m.geom_conaffinity[g[0]] == YARN | FINGER | SPREADER | PUSHER
    warps = np.concatenate(sim.warp_geoms)
    for w in warps:
        assert not (m.geom_contype[w] & m.geom_conaffinity[g[0]]) and not (m.geom_contype[g[0]] & m.geom_conaffinity[w])
    assert m.geom_conaffinity[sim.yarn_geoms[0]] & m.geom_contype[g[0]]
    # wool on wool: the yarn's friction, from the higher-priority neighbour side
    assert m.geom_friction[g[0], 0] == sim.cfg.yarn.friction and m.geom_priority[g[0]] == 1


def test_a_neighbour_laid_over_the_presented_yarn_is_touched_and_a_parked_one_is_not():
    sim = _sim()
    assert not _carpet_contacts(sim)
    sim.place_neighbour_knot(sim.yarn_points() + [0.0, 0.0, 0.9e-3])  # just above the yarn: overlapping
    assert any(n.startswith("yarn/") for n in _carpet_contacts(sim))
    sim.place_neighbour_knot(None)
    assert not _carpet_contacts(sim)


def test_only_the_knot_body_collides_not_its_free_tails():
    z = np.array([8.4, 6.9, 5.4, 3.9, 2.4, 1.8, 2.9, 1.3, 0.7, 4.2, 5.7, 7.2]) * 1e-3
    pts = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    mask = nk.body_mask(pts, 4e-3)
    # tails: from end 0 while the next point is above 4 mm; from end 1 while the inner point is
    assert mask.tolist() == [False, False] + [True] * 7 + [False, False]
    assert nk.body_mask(pts, 0.02).all() and not nk.body_mask(pts, 0.0).any()
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=ON)
    u = env.unwrapped
    shape = u.knot_shape() + [0.0, 0.0, 0.01]  # the presented pile's shape, raised out of the way
    shape[3:, 2] = np.linspace(1e-3, 2e-3, len(shape) - 3)  # down on the fell but the first 3 points: a free tail
    env.reset(seed=0, options={"neighbour_knot": shape})
    ct = u.sim.model.geom_contype[u.sim.neighbour_geoms]
    want = nk.body_mask(shape, u.cfg.task.seated_height)
    assert not want[:2].any() and want.any()
    assert np.array_equal(ct == nk.CONTYPE, want)


def test_reset_options_are_checked():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    shape = env.unwrapped.knot_shape()
    with pytest.raises(ValueError, match="fell.neighbour_knot=True"):
        env.reset(seed=0, options={"neighbour_knot": shape})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(seed=0, options={"neighbor_knot": shape})
    on = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=ON)
    with pytest.raises(ValueError, match="neighbour knot shape"):
        on.reset(seed=0, options={"neighbour_knot": shape[:5]})


def test_the_neighbour_sits_two_pitches_to_the_left_and_the_same_seed_gives_the_same_trajectory():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=ON)
    u = env.unwrapped
    shape = u.knot_shape() + [0.0, 0.0, 2e-3]
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=5, options={"neighbour_knot": shape})
        p = shape + [-2 * u.cfg.warp.pitch, 0.0, u.cfg.fell.z_top]
        np.testing.assert_allclose(u.sim.data.mocap_pos[_mocap(u.sim)], (p[1:] + p[:-1]) / 2)
        pol = SymmetricKnotPolicy(env)
        for _ in range(60):
            obs, *_ = env.step(pol.predict(obs)[0])
        runs.append(obs)
    np.testing.assert_array_equal(runs[0], runs[1])
    # and a reset without the option takes it away again
    env.reset(seed=5)
    assert np.all(u.sim.model.geom_contype[u.sim.neighbour_geoms] == 0)


def _tie(env, seed, options=None):
    obs, info = env.reset(seed=seed, options=options)
    pol = SymmetricKnotPolicy(env)
    while True:
        obs, _, te, tr, info = env.step(pol.predict(obs)[0])
        if te or tr:
            return info


def test_a_neighbour_on_the_target_pair_itself_spoils_the_knot():
    """The geometry acts: the previous knot's shape moved onto this knot's own warps blocks the new knot.

    With noslip passes on throughout and the ball-joint yarn (standard's earlier model), on fast's
    coarse warps and step. With noslip only for the pull (sim.noslip_phase, both fidelities' default), the
    soft friction lets the new yarn slide down past the compliant neighbour on this seed and
    the knot seats anyway (at standard too; at level 1 it was blocked on 3 of 4 seeds), and so did a 28-segment
    hinge-pair yarn with noslip on: the defaults judge a neighbour on the knot's own warps leniently
    (docs/explanation/loom.md).
    """
    cfg = {**ON, **EXACT_BALL}
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=cfg)
    first = _tie(env, 0)
    assert first["is_success"], first["failure_reason"]
    assert first["knot_shape"].shape == (env.unwrapped.cfg.yarn.segments + 1, 3)
    on_itself = first["knot_shape"] + [2 * env.unwrapped.cfg.warp.pitch, 0.0, 0.0]
    assert not _tie(env, 0, {"neighbour_knot": on_itself})["is_success"]


@pytest.mark.slow
def test_at_standard_fidelity_a_knot_verifies_beside_the_previous_one():
    env = gym.make("knotenv/SymmetricKnot-v0", config=ON)
    first = _tie(env, 0)
    assert first["is_success"], first["failure_reason"]
    second = _tie(env, 1, {"neighbour_knot": first["knot_shape"]})
    assert second["is_success"], second["failure_reason"]
