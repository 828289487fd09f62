"""The woven hold test (knotenv.knots.hold_tests): the next weft beaten over a knot, then the pulls.

Posed knots from tests/knot_poses.py at fast fidelity, each placement ~1.4 s of simulated time.
"""

import numpy as np
import pytest

from knotenv.config import make_config
from knotenv.configtree import ConfigError
from knotenv.knots import catalog
from knotenv.knots.hold_tests import (
    hold_test_plan,
    open_side,
    place_weft,
    run_hold_test,
    shed_layers,
    shed_opening,
)
from knotenv.knots.pulltest import pull_test
from knotenv.sim.simulator import Simulator
from knotenv.sim.weft import dent_force, window_width
from tests.knot_poses import ghiordes, persian
from tests.test_pulltest import PERSIAN_CFG, _released, _settle, _state


def _limits(c):
    t = c.task
    return dict(
        force=t.pull_force,
        duration=t.pull_duration,
        seat_tolerance=t.seat_tolerance,
        knot_radius=2.5e-3,
        ramp=t.pull_ramp,
        seated_height=t.seated_height,
        max_creep=t.pull_max_creep,
    )


def _cfg(extra=None, persian_yarn=True):
    return make_config({**(PERSIAN_CFG if persian_yarn else {}), "task.hold_test": "woven", **(extra or {})}, "fast")


def _settled_persian(c, **pose):
    return _settle(_released(persian(c, r_wrap=1.0e-3, **pose), c))


def test_the_catalog_names_each_knots_hold_test():
    assert catalog.get("symmetric").hold_test == "bare"
    assert catalog.get("asymmetric").hold_test == "woven"
    assert hold_test_plan("catalog", "woven") == (("woven",), "woven")
    assert hold_test_plan("both", "bare") == (("woven", "bare"), "bare")  # the deciding test runs last
    assert hold_test_plan("bare", "woven") == (("bare",), "bare")
    with pytest.raises(ValueError, match="hold_test"):
        catalog.KnotSpec("k", "k", "k-v0", ("L-under←, L-over→, R-under→",), 1, "m:C", hold_test="glued")


def test_only_a_woven_test_builds_the_weft():
    assert Simulator(make_config(fidelity="fast")).weft is None
    assert Simulator(_cfg()).weft is not None


def test_a_posed_persian_knot_holds_the_woven_test_and_the_weft_never_enters_the_yarn():
    c = _cfg()
    s = _settled_persian(c)
    res, placed = run_hold_test("woven", s, **_limits(c))
    assert res.class_before == "asymmetric"
    assert res.holds, res.reason
    # measured at every frame of the insertion and the beat: never deeper than the contact margin
    assert set(placed.depths) >= {"insert", "close", "beat"}
    assert placed.penetration == max(placed.depths[k] for k in ("insert", "close", "beat"))
    assert placed.penetration <= c.sim.contact.solimp[2]
    assert placed.depths["insert"] == 0.0  # the weft passes the open shed clear of the yarn
    assert placed.weft_height < c.task.seated_height  # it lies on the knot
    assert placed.front == tuple(k for k in range(s.n_warps) if shed_layers(s, 1)[k] < 0)


def test_the_same_persian_knot_fails_the_z_pull_once_its_weft_is_removed():
    """What holds the Persian knot's open side is the weft: beaten over it, then taken away, the +z pull strips."""
    c = _cfg()
    s = _settled_persian(c)
    k = _state(s)[0]
    assert open_side(k.word) == 1  # the right warp, which the knot's word crosses once
    place_weft(s, open_side(k.word))
    s.weft.remove(s.model, s.data)
    t = c.task
    res = pull_test(s, t.pull_force, t.pull_duration, t.seat_tolerance, 2.5e-3, ramp=t.pull_ramp)
    assert res.class_before == "asymmetric"
    assert not res.holds and "+z" in res.reason, res.reason


def test_a_draped_unknotted_yarn_with_the_weft_beaten_over_it_fails():
    c = _cfg(persian_yarn=False)
    s = _released(None, c)
    res, placed = run_hold_test("woven", s, **_limits(c))
    assert placed is not None and placed.reason is None
    assert not res.holds and res.class_before == "none" and res.reason == "no knot before the pull"


def test_a_persian_collar_round_one_warp_with_its_end_not_behind_the_other_fails():
    c = _cfg()
    s = _released(persian(c, right_behind=False), c)
    assert _state(s)[0].knot_class == "none"
    res, _ = run_hold_test("woven", _settle(s), **_limits(c))
    assert not res.holds


def test_a_tied_symmetric_knot_passes_both_tests():
    c = _cfg(persian_yarn=False)
    s = _settle(_released(ghiordes(c, z0=0.6e-3, dz=1.0e-3, collar_rise=1.1e-3), c))
    start = s.get_state()
    bare, _ = run_hold_test("bare", s, **_limits(c))
    assert bare.class_before == "symmetric" and bare.holds, bare.reason
    s.set_state(start)
    s.weft_restore()
    woven, placed = run_hold_test("woven", s, **_limits(c))
    assert woven.class_before == "symmetric" and woven.holds, woven.reason
    assert placed.penetration <= c.sim.contact.solimp[2]


def test_a_fast_beat_drives_the_weft_into_the_yarn_and_the_test_says_so():
    """The penetration check can fail: the sley landing at 0.1 m/s instead of weft.beat_speed (0.27 mm measured)."""
    c = _cfg({"weft.beat_speed": 0.1})
    res, placed = run_hold_test("woven", _settled_persian(c), **_limits(c))
    assert placed.penetration > c.sim.contact.solimp[2]
    assert not res.holds and "penetrated" in res.reason


def test_the_beat_up_force_sets_each_dents_force_and_how_far_the_weft_comes_down():
    c = _cfg()
    s = Simulator(c)
    acts = s.weft.dent_act
    assert np.allclose(s.model.actuator_forcerange[acts], [[-dent_force(c), dent_force(c)]] * len(acts))
    assert dent_force(c) == pytest.approx(c.weft.beat_force_per_width * c.warp.pitch)
    weak = _cfg({"weft.beat_force_per_width": 2.0})
    high = place_weft(_settled_persian(weak), 1).weft_height
    low = place_weft(_settled_persian(c), 1).weft_height
    assert high > low + 0.5e-3  # a weak sley leaves the weft above the knot


@pytest.mark.parametrize(
    ("field", "value", "read"),
    [
        ("weft.radius", 0.3e-3, lambda s: s.model.geom_size[s.weft.geoms[0], 0]),
        ("weft.segments", 10, lambda s: len(s.weft.geoms)),
        ("weft.linear_density", 4e-4, lambda s: s.model.body_mass[s.weft.bodies[1]]),
        ("weft.mass_scale", 500.0, lambda s: s.model.body_mass[s.weft.bodies[1]]),
        ("weft.friction", 0.3, lambda s: s.model.geom_friction[s.weft.geoms[0], 0]),
        ("weft.insertion_height", 25e-3, lambda s: s.data.xpos[s.weft.bodies[0], 2]),
    ],
)
def test_each_weft_field_reaches_the_model(field, value, read):
    base, changed = Simulator(_cfg()), Simulator(_cfg({field: value}))
    assert read(changed) != pytest.approx(read(base))


def test_the_dents_take_the_wefts_friction_unless_given_their_own():
    """weft.dent_friction: -1 leaves the sley's dents on weft.friction; a value of their own rules their contacts
    with the weft (a higher contact priority than the weft's)."""

    def dents(s):
        g = [i for i in range(s.model.ngeom) if "dent" in s.model.geom(i).name]
        return s.model.geom_friction[g, 0], s.model.geom_priority[g], s.model.geom_priority[s.weft.geoms[0]]

    mu, prio, weft_prio = dents(Simulator(_cfg({"weft.friction": 0.8})))
    assert len(mu) > 0 and np.allclose(mu, 0.8) and np.all(prio > weft_prio)
    mu, _, _ = dents(Simulator(_cfg({"weft.friction": 0.8, "weft.dent_friction": 0.3})))
    assert np.allclose(mu, 0.3)
    with pytest.raises(ConfigError, match="dent_friction"):
        _cfg({"weft.dent_friction": -0.5})


def test_the_weft_spans_the_window_beyond_its_outer_warps():
    c = _cfg()
    s = Simulator(c)
    length = np.linalg.norm(np.diff(s.weft.points(s.data), axis=0), axis=1).sum() + 2.5e-3
    assert length > window_width(c)


def test_the_loom_beats_with_the_knot_envs_beat_up_force():
    """One field, both envs: the loom cycle's sley press gets weft.beat_force_per_width times its patch width."""
    import gymnasium as gym

    import knotenv  # noqa: F401  (registers the env ids)

    env = gym.make(
        "knotenv/LoomCycle-v0",
        knot_env_id="knotenv/AsymmetricKnot-v0",
        rows=1,
        knots=2,
        fidelity="fast",
        config={"weft.beat_force_per_width": 100.0},
    )
    try:
        geo = env.unwrapped.mech.geo
        assert geo.beat_force == pytest.approx(100.0 * geo.n_warps * geo.pitch)
        m = env.unwrapped.mech.model
        press = m.actuator("sley/press").id
        assert m.actuator_forcerange[press, 1] == pytest.approx(geo.beat_force)
        assert env.unwrapped.knot_task.hold_test == "woven"  # its knots are judged by the same woven test
    finally:
        env.close()


def test_the_woven_test_refuses_warps_it_cannot_swing():
    with pytest.raises(ValueError, match="neighbour_model"):
        Simulator(_cfg({"warp.neighbour_model": "static"}))


def test_the_weft_tension_contact_shell_and_shed_angle_reach_the_scene():
    c = _cfg({"weft.tension": 0.7, "weft.contact_margin": 0.05e-3, "weft.shed_half_angle": 6.0})
    s = Simulator(c)
    s.weft.tension(s.data, both=True)
    assert s.data.xfrc_applied[list(s.weft.ends), 0] == pytest.approx([-0.7, 0.7])
    assert np.allclose(s.model.geom_margin[s.weft.geoms], 0.05e-3)
    assert shed_opening(s) == pytest.approx((c.warp.z_top - c.fell.z_top) * np.tan(np.radians(6.0)))
    assert shed_opening(s) > shed_opening(Simulator(_cfg()))


@pytest.mark.parametrize(
    ("field", "value"),
    [("weft.shed_time", 0.1), ("weft.carrier_speed", 0.25), ("weft.beat_time", 0.3), ("weft.lock_time", 0.2)],
)
def test_each_step_of_the_weaving_takes_its_configured_time(field, value):
    def duration(extra):
        c = _cfg({**extra}, persian_yarn=False)
        return place_weft(_released(None, c), 1).duration

    base = duration({})
    assert duration({field: value}) > base + 0.04  # each variant lengthens its step by at least 40 ms
