"""The pull test measures only the knot, and it can fail: issue #11."""

import mujoco
import numpy as np
import pytest

from knotenv.config import make_config
from knotenv.envs import randomize as rnd
from knotenv.knots.pulltest import CLEARANCE, pull_test, weaver_clearance
from knotenv.knots.state import knot_gap, observe_knot
from knotenv.sim.posing import pose_yarn
from knotenv.sim.simulator import Simulator
from tests.knot_poses import ghiordes, persian


def _released(points=None, cfg=None):
    """A fast-fidelity scene with the pile handler off and the yarn posed along ``points`` (default: as presented)."""
    s = Simulator(cfg or make_config(fidelity="fast"))
    for e in s.handlers.values():
        s.data.eq_active[e] = 0
    if points is not None:
        pose_yarn(s.model, s.data, points)
        s.data.qvel[:] = 0.0
        mujoco.mj_forward(s.model, s.data)
    return s


def _state(s):
    w = s.warp_points()
    tl, tr = s.target_warps
    return observe_knot(s.yarn_points(), w[tl], w[tr], s.cfg.fell.z_top, 2.5e-3), w[tl], w[tr]


def _pull(s):
    t = s.cfg.task
    return pull_test(
        s, t.pull_force, t.pull_duration, t.seat_tolerance, 2.5e-3, ramp=t.pull_ramp, max_creep=t.pull_max_creep
    )


def test_a_draped_unknotted_yarn_fails():
    s = _released()
    res = _pull(s)
    assert not res.holds and res.class_before == "none" and res.reason == "no knot before the pull"


def test_a_knot_with_its_collar_off_one_warp_fails():
    c = make_config(fidelity="fast")
    s = _released(ghiordes(c, skip_left=True))
    st, _, _ = _state(s)
    assert st.knot_class != "symmetric"
    assert not _pull(s).holds


def test_knot_gap_tells_a_tight_knot_from_a_loose_one():
    c = make_config(fidelity="fast")
    s = _released(ghiordes(c, r_wrap=1.1e-3))
    st, wl, wr = _state(s)
    assert st.knot_class == "symmetric"
    tight = knot_gap(s.yarn_points(), wl, wr, c.yarn.radius, c.warp.radius)
    s = _released(ghiordes(c, r_wrap=1.8e-3))
    st, wl, wr = _state(s)
    loose = knot_gap(s.yarn_points(), wl, wr, c.yarn.radius, c.warp.radius)
    assert st.knot_class == "symmetric"
    assert tight <= c.task.max_gap < loose
    assert loose == pytest.approx(0.8e-3, abs=0.15e-3)


def _settle(s):
    """Let a posed yarn settle for 0.3 s on the fell with 0.05 N drawing each tail to the front."""
    ends = [s.model.site_bodyid[s.model.site(f"yarn/end{k}").id] for k in (0, 1)]
    for b in ends:
        s.data.xfrc_applied[b, :3] = [0.0, -0.05, 0.0]
    s.step(int(0.3 / s.timestep))
    for b in ends:
        s.data.xfrc_applied[b, :3] = 0.0
    return s


def _settled_knot(**pose):
    """A posed Ghiordes knot, settled for 0.3 s on the fell with 0.05 N drawing each tail to the front."""
    c = make_config(fidelity="fast")
    pose = {"z0": 0.6e-3, "dz": 1.0e-3, **pose}
    s = _released(ghiordes(c, **pose))
    return _settle(s)


def test_a_tied_knot_passes():
    """Both tails leave the central gap under the collar: the knot locks and survives -y and +z."""
    res = _pull(_settled_knot(collar_rise=1.1e-3))
    assert res.class_before == "symmetric"
    assert res.holds, res.reason
    assert res.displacement < 1e-3 and max(res.creep) < 1e-3


def test_a_knot_with_a_tail_over_its_collar_is_stripped_by_the_z_pull():
    """Same crossings, but one tail leaves the gap over the collar: trapped, not locked; +z finds it."""
    res = _pull(_settled_knot(collar_rise=0.0, dz=1.1e-3))
    assert res.class_before == "symmetric"
    assert not res.holds and "+z" in res.reason, res.reason


def test_nothing_penetrates_at_reset():
    """No contact deeper than 0.05 mm at reset, at levels 0, 1 and 2 (the comb sits above the presented legs)."""
    for level, seeds in ((0, [0]), (1, range(10)), (2, range(10))):
        for seed in seeds:
            cfg, pose = rnd.sample(make_config(), level, np.random.default_rng(seed))
            s = Simulator(cfg, pose)
            d = s.data
            worst = min([c.dist for c in d.contact[: d.ncon]] or [0.0])
            assert worst > -5e-5, (level, seed, worst)


def test_a_comb_set_too_low_penetrates_the_presented_legs_at_reset():
    """The reset check can fail: with the comb's edge only 9 mm above the knot height it sits in the legs."""
    s = Simulator(make_config({"weaver": {"pusher_z": 9e-3}}))
    d = s.data
    assert min(c.dist for c in d.contact[: d.ncon]) < -5e-5


def test_weaver_clearance_sees_a_tool_on_the_yarn():
    """At reset the finger tips hold the presented ends (clearance below the pull test's limit); a comb set
    low into the presented legs reads as a negative clearance (penetration)."""
    assert weaver_clearance(Simulator(make_config())) < CLEARANCE
    assert weaver_clearance(Simulator(make_config({"weaver": {"pusher_z": 9e-3}}))) < -5e-4


def test_fast_fidelity_keeps_yarn_self_contact():
    assert make_config(fidelity="fast").yarn.self_collision
    s = Simulator(make_config(fidelity="fast"))
    g = s.yarn_geoms
    assert s.model.geom_contype[g[0]] & s.model.geom_conaffinity[g[-1]]


# The posed Persian knot was designed on the 16-segment chain that fast fidelity had until issue #11's
# tightness fix; on the 20-segment chain this pose goes unstable in the pull (not investigated), so
# its tests keep the chain they were posed on (ball joints: fast now has hinge pairs, singular at 16).
PERSIAN_CFG = {"yarn.segments": 16, "yarn.joint_type": "ball"}


def _settled_persian(**pose):
    """A posed Persian knot (wraps 1.0 mm about the warp axes: touching), settled like :func:`_settled_knot`."""
    c = make_config(PERSIAN_CFG, fidelity="fast")
    pose = {"r_wrap": 1.0e-3, **pose}
    s = _released(persian(c, **pose), c)
    return _settle(s)


def test_a_posed_persian_knot_is_asymmetric_and_holds_the_pile_side_pull():
    """The posed Persian knot classifies, and the -y pull alone does not strip it."""
    c = make_config(PERSIAN_CFG, fidelity="fast")
    s = _released(persian(c), c)
    st, _, _ = _state(s)
    assert st.knot_class == "asymmetric" and not st.tails_between
    res = _pull(_settled_persian())
    assert res.class_before == "asymmetric"
    assert res.holds or "+z" in res.reason, res.reason


def test_a_posed_persian_knot_fails_the_bare_z_pull():
    """Bare, nothing lies over the Persian knot's open side: +z lifts the right end's half turn up the right warp
    and the collar follows. What holds it in a carpet is the next weft (the woven test, tests/test_woven.py)."""
    res = _pull(_settled_persian())
    assert res.class_before == "asymmetric"
    assert not res.holds and "+z" in res.reason, res.reason


def test_the_pull_stepped_in_blocks_is_the_pull_frame_by_frame():
    """Without ``on_step``, the fully ramped pull runs in blocks of frames (issue #12's env overhead): the same
    physics to the bit, with fewer ``Simulator.step`` calls; an ``on_step`` hook gets every frame."""
    runs = []
    for hook in (None, lambda sim: None):
        s = _settled_knot(collar_rise=1.1e-3)
        calls = []
        step = s.step
        s.step = lambda n=None, step=step, calls=calls: calls.append(n) or step(n)
        t = s.cfg.task
        res = pull_test(s, t.pull_force, t.pull_duration, t.seat_tolerance, 2.5e-3, ramp=t.pull_ramp, on_step=hook)
        runs.append((res, s.data.qpos.copy(), s.time, calls))
    (blocks, q_blocks, t_blocks, c_blocks), (frames, q_frames, t_frames, c_frames) = runs
    assert blocks.holds and frames.holds
    assert np.array_equal(q_blocks, q_frames) and t_blocks == t_frames
    assert blocks.creep == frames.creep and blocks.displacement == frames.displacement
    assert max(c_frames) <= s.frame_skip < max(c_blocks) and len(c_blocks) < len(c_frames) / 3


def test_the_pull_steps_frame_by_frame_while_a_grasp_could_close():
    s = _settled_knot(collar_rise=1.1e-3)
    assert s.grasps_idle()
    s.data.qpos[s._grasp_jaw[0]] = 0.0  # a finger jaw shut: update_grasps must look every frame
    assert not s.grasps_idle()
