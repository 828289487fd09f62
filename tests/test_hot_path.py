"""The per-step shortcuts of issue #12 give exactly the numbers of the numpy calls they replace.

(The env's overhead budget at fast fidelity is 10 % of ``mj_step``; these helpers keep it there, and a
bit-identical trajectory keeps every recorded result valid.)
"""

import dataclasses

import gymnasium as gym
import numpy as np

import knotenv  # noqa: F401
from knotenv.knots import topology
from knotenv.knots.state import knot_wraps, with_wraps
from knotenv.policies.scripted import SymmetricKnotPolicy
from knotenv.sim.fast import clip


def test_clip_is_np_clip():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(0, 2, 200), [-0.0, 0.0, 1.0, -1.0, np.inf, -np.inf]])
    lo, hi = rng.uniform(-1.5, 0, x.size), rng.uniform(0, 1.5, x.size)
    assert np.array_equal(clip(x, lo, hi), np.clip(x, lo, hi))
    assert np.array_equal(clip(x, -1.0, 1.0), np.clip(x, -1.0, 1.0))
    assert np.isnan(clip(np.array([np.nan]), -1.0, 1.0)[0])


def test_interp_is_np_interp():
    rng = np.random.default_rng(2)
    for _ in range(200):
        xp = np.sort(rng.normal(0, 1, rng.integers(2, 8)))
        fp = rng.normal(0, 1, xp.size)
        x = np.concatenate([rng.normal(0, 2, 30), xp, [np.nan]])  # beyond both ends, on the knots, NaN
        assert np.array_equal(topology.interp(x, xp, fp), np.interp(x, xp, fp), equal_nan=True)
    strided = rng.normal(0, 1, (5, 3))  # a column of points, as the warps are read
    assert np.array_equal(
        topology.interp(x, np.sort(strided[:, 2]), strided[:, 0]),
        np.interp(x, np.sort(strided[:, 2]), strided[:, 0]),
        equal_nan=True,
    )


def test_ascending_is_the_numpy_check():
    rng = np.random.default_rng(1)
    for _ in range(500):
        z = rng.integers(0, 4, rng.integers(1, 10)).astype(float)  # ties and both orders
        assert topology.ascending(z) == bool((z[1:] >= z[:-1]).all())


def test_with_wraps_is_dataclasses_replace():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    env.reset(seed=0)
    k = env.unwrapped._knot
    new = with_wraps(k, (0.25, -0.5))
    assert new == dataclasses.replace(k, wraps=(0.25, -0.5)) and new is not k and k.wraps != (0.25, -0.5)


def test_knot_wraps_match_the_full_observation_bit_for_bit():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", randomize=1)
    obs, _ = env.reset(seed=3)
    u = env.unwrapped
    policy = SymmetricKnotPolicy(env)
    tl, tr = u.sim.target_warps
    for step in range(120):
        obs, *_ = env.step(policy.predict(obs)[0])
        if step % 10 == 0:
            y, w = u.sim.yarn_points(), u.sim.warp_points()
            left, right = topology.warp_line(w[tl]), topology.warp_line(w[tr])
            assert knot_wraps(y, w[tl], w[tr]) == topology.winding_pair(y, topology.sample_warps(y, left, right))
    flipped = knot_wraps(y, w[tl][::-1], w[tr][::-1])  # warps top to bottom: the sorting path, same turns
    assert np.allclose(flipped, knot_wraps(y, w[tl], w[tr]), atol=1e-12)


def test_warp_tensions_read_from_the_leading_rows_match_the_equality_search():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", randomize=1)
    obs, _ = env.reset(seed=3)
    sim = env.unwrapped.sim
    assert sim._pin_rows == 3 * sim.n_warps  # the shortcut is on for the scene's warps
    policy = SymmetricKnotPolicy(env)
    contacts = 0
    for _ in range(120):  # into the wrap: contacts, grasps and handlers add rows after the pins
        obs, *_ = env.step(policy.predict(obs)[0])
        sim._eq_forces = None
        np.testing.assert_array_equal(sim.warp_tensions(), sim.equality_forces()[sim.pin_eqs])
        contacts = max(contacts, sim.data.ncon)
    assert contacts > 5 and sim.warp_tensions().min() > 0.5 * sim.cfg.warp.tension


def test_handler_forces_read_from_the_row_layout_match_the_equality_search():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", randomize=1)
    obs, _ = env.reset(seed=3)
    sim = env.unwrapped.sim
    assert sim._eq_rows is not None  # connects and joint couplings only: the shortcut is on
    policy = SymmetricKnotPolicy(env)
    held = 0
    for _ in range(120):  # handlers on, then handed over one by one, with contacts and grasps adding rows
        obs, *_ = env.step(policy.predict(obs)[0])
        sim._eq_forces = None
        search = sim.equality_forces()[sim._handler_eqs].tolist()
        assert sim._handler_forces() == search
        held += sum(f > 0.0 for f in search)
    assert held > 50
