"""The loom's warp sheet (issue #13): per-warp positions and tensions, the window a knot is tied in."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.envs.randomize import LEVELS
from knotenv.envs.warp_sheet import WarpSheet, WarpWindow

PITCH, TENSION = 2.5e-3, 15.0


def test_nominal_window_is_the_regular_grid():
    w = WarpSheet.nominal(12, PITCH, TENSION).window(4, 2)
    assert w.pitch == pytest.approx(PITCH)
    assert np.allclose(w.dx, 0.0, atol=1e-12)
    assert w.tension == (TENSION,) * 6
    assert w.left_pair_x == pytest.approx(-2 * PITCH)


def test_level_0_draws_nothing_and_level_1_stays_in_its_tolerances():
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert np.array_equal(WarpSheet.draw(12, PITCH, TENSION, 0, rng).x, WarpSheet.nominal(12, PITCH, TENSION).x)
    assert rng.bit_generator.state == state
    r = LEVELS[1]
    pitches, tensions = [], []
    for seed in range(50):
        s = WarpSheet.draw(12, PITCH, TENSION, 1, np.random.default_rng(seed))
        pitches += list(np.diff(s.x))
        tensions += list(s.tension)
    pitches, tensions = np.array(pitches), np.array(tensions)
    assert np.all(np.abs(pitches / PITCH - 1) <= r.pitch + 1e-9)
    assert np.all((tensions >= TENSION * r.tension[0]) & (tensions <= TENSION * r.tension[1]))
    assert np.std(pitches) > 0.005 * PITCH and np.std(tensions) > 0.5  # each warp differs


def test_windows_of_neighbouring_pairs_share_their_warps():
    s = WarpSheet.draw(12, PITCH, TENSION, 2, np.random.default_rng(3))
    a, b = s.window(4, 2), s.window(6, 2)
    assert a.tension[2:] == b.tension[:4]  # warps 4..7 are in both windows
    assert np.diff(s.x)[4] == pytest.approx(a.pitch) and np.diff(s.x)[6] == pytest.approx(b.pitch)
    mid_a, mid_b = (s.x[4] + s.x[5]) / 2, (s.x[6] + s.x[7]) / 2
    assert b.left_pair_x == pytest.approx(mid_a - mid_b)
    with pytest.raises(ValueError, match="selvedge"):
        s.window(1, 2)  # reaches past the sheet's first warp


@pytest.fixture(scope="module")
def env():
    e = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    yield e
    e.close()


def test_the_knot_scene_stands_and_pulls_each_warp_as_the_window_says(env):
    w = WarpWindow(2.6e-3, (1e-4, -1e-4, 0.0, 0.0, 5e-5, 0.0), (11.0, 19.0, 13.0, 17.0, 15.0, 12.0), -5.3e-3)
    _, info = env.reset(seed=0, options={"warps": w})
    u = env.unwrapped
    home = u.ctrl_to_action(np.array([a.home for a in u.actuators]))
    for _ in range(10):
        _, _, _, _, info = env.step(home)
    x = u.sim.warp_points()[:, 0, 0]
    nominal = (np.arange(-2, 4) - 0.5) * 2.6e-3
    assert np.allclose(x, nominal + np.array(w.dx), atol=2e-5)
    assert np.allclose(u.sim.warp_tensions(), w.tension, atol=0.3)  # read back from the pins
    assert info["warp_pitch"] == pytest.approx(2.6e-3)
    assert u.cfg.warp.tension == pytest.approx(15.0)  # the target pair's mean: the tension penalty's nominal
    env.reset(seed=0)  # without the option: the env's own (here nominal) warps again
    assert u.cfg.warp.pitch == pytest.approx(2.5e-3)
    m = u.sim.model
    assert [-m.actuator_biasprm[m.actuator(f"loom/w{k}_tension").id, 0] for k in range(6)] == [15.0] * 6


@pytest.mark.parametrize(
    "change, field",
    [
        ({"pitch": 0.9e-3}, "pitch"),  # no gap between 1 mm warps
        ({"pitch": 20e-3}, "warp.pitch"),
        ({"tension": (15.0,) * 5 + (200.0,)}, "tension"),
        ({"tension": (15.0,) * 5}, "tension"),
        ({"dx": (0.0,) * 5 + (float("nan"),)}, "dx"),
        ({"dx": (0.0,) * 5 + (2e-3,)}, "dx"),
        ({"left_pair_x": 0.0}, "left_pair_x"),
    ],
)
def test_a_bad_window_is_refused_naming_the_field_and_the_env_keeps_working(env, change, field):
    good = WarpSheet.nominal(12, PITCH, TENSION).window(4, 2)
    env.reset(seed=1)
    u = env.unwrapped
    sim = u.sim
    with pytest.raises(ValueError, match=field):
        env.reset(seed=1, options={"warps": dataclasses.replace(good, **change)})
    assert u.sim is sim  # nothing was rebuilt
    env.step(np.zeros(env.action_space.shape))
    with pytest.raises(ValueError, match="unknown"):
        env.reset(seed=1, options={"warps": {"pitch": PITCH}})


def test_the_loom_ties_each_knot_in_its_own_window_of_one_sheet():
    loom = gym.make("knotenv/LoomCycle-v0", pattern="star", rows=1, knots=3, randomize=1, fidelity="fast")
    try:
        loom.reset(seed=4)
        u = loom.unwrapped
        s = u.sheet
        sel = u.lc.loom.selvedge_warps
        assert np.ptp(s.tension) > 0 and np.ptp(np.diff(s.x)) > 0  # per-warp variation at level 1
        assert u.knot_task.cfg.warp.pitch == pytest.approx(s.x[sel + 1] - s.x[sel])
        bias = u.mech.model.actuator_biasprm
        assert [-bias[u.mech.model.actuator(f"warp/w{j}_tension").id, 0] for j in range(len(s.x))] == pytest.approx(
            list(s.tension)
        )
        assert u.mech.geo.pair_x(1) == pytest.approx((s.x[sel + 2] + s.x[sel + 3]) / 2)
        loom.reset(seed=4)
        assert np.array_equal(u.sheet.x, s.x)  # same seed, same sheet
        loom.reset(seed=5)
        assert not np.array_equal(u.sheet.x, s.x)
    finally:
        loom.close()
