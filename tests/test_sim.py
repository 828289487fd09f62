"""Simulator wrapper: dt, state round trip, grasps, instability detection."""

import numpy as np

from knotenv.config import make_config
from knotenv.sim.simulator import Simulator
from knotenv.sim.yarn import segment_lengths


def test_dt_is_timestep_times_frame_skip():
    cfg = make_config(fidelity="fast")
    sim = Simulator(cfg)
    assert sim.dt == cfg.sim.timestep * cfg.sim.frame_skip
    sim.set_ctrl(sim.ctrl_default)
    sim.step()
    assert np.isclose(sim.time, sim.dt)


def test_state_round_trip_reproduces_the_trajectory():
    sim = Simulator(make_config(fidelity="fast"))
    sim.set_ctrl(sim.ctrl_default)
    sim.step()
    s = sim.get_state()
    sim.step()
    sim.step()
    a = sim.yarn_points()
    sim.set_state(s)
    sim.step()
    sim.step()
    assert np.array_equal(a, sim.yarn_points())


def test_yarn_points_run_from_end0_to_end1_along_the_presented_pile():
    cfg = make_config(fidelity="fast")
    sim = Simulator(cfg)
    pts = sim.yarn_points()
    assert pts.shape == (cfg.yarn.segments + 1, 3)
    assert pts[0, 0] < 0 < pts[-1, 0]  # end 0 presented on the left
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.allclose(seg, segment_lengths(cfg.yarn), rtol=1e-6)
    assert np.isclose(seg.sum(), cfg.yarn.length)
    assert np.allclose(sim.site("yarn/end0"), pts[0]) and np.allclose(sim.site("yarn/end1"), pts[-1])


def test_closing_the_finger_grip_near_the_yarn_end_grasps_it():
    sim = Simulator(make_config(fidelity="fast"))
    ctrl = sim.ctrl_default.copy()
    assert not any(sim.grasp_active().values())
    ctrl[list(sim.actuator_names).index("weaver/finger_grip")] = 0.0  # close
    sim.set_ctrl(ctrl)
    for _ in range(5):
        sim.step()
    g = sim.grasp_active()
    assert g["grasp_l"] and g["grasp_r"] and not g["pile_0"]


def test_instability_is_detected_not_raised():
    sim = Simulator(make_config(fidelity="fast"))
    sim.data.qvel[:] = 1e9
    ok = sim.step()
    assert not ok and sim.unstable
    assert not sim.step()  # stays refused until reset
    sim.reset()
    assert not sim.unstable and sim.step()


def test_a_state_that_mujoco_resets_is_still_reported_unstable():
    """MuJoCo replaces a NaN or huge qpos/qvel by qpos0 and warns; the reset state looks finite, the warning not."""
    for field in ("qpos", "qvel"):
        sim = Simulator(make_config(fidelity="fast"))
        getattr(sim.data, field)[-1] = np.nan
        assert not sim.step() and sim.unstable, field
        assert np.isfinite(sim.data.qpos).all()  # what MuJoCo left: only the warning tells


def test_equality_forces_follow_the_physics_stepped_outside_the_wrapper():
    """``equality_forces`` is computed once per step; stepping ``mj_step`` directly must not leave it stale."""
    import mujoco

    sims = Simulator(make_config(fidelity="fast")), Simulator(make_config(fidelity="fast"))
    for s in sims:
        s.step()
    first = sims[0].equality_forces().copy()  # read (and kept) after the wrapper's step
    for s in sims:
        for _ in range(20):
            mujoco.mj_step(s.model, s.data)
    after = sims[0].equality_forces()
    assert not np.array_equal(first, after)
    assert np.array_equal(after, sims[1].equality_forces())  # = a first reading of the same state


def _pull_end0(hold: float, force: float, steps: int = 5) -> bool:
    """Pull yarn end 0 with ``force`` N in -y while the handler holds it; is the handler still holding?"""
    # the standard model: a free end yanked at 0.3 N whips its joints past 90 deg, where fast's hinge pairs are
    # singular (docs/explanation/model.md), and at fast's 0.833 ms step the 24 ball joints go unstable too; this checks
    # the handler, not that limit
    cfg = make_config({"weaver.handler_hold": hold}, fidelity="standard")
    sim = Simulator(cfg)
    sim.set_ctrl(sim.ctrl_default)
    body = sim.model.site_bodyid[sim.model.site("yarn/end0").id]
    sim.data.xfrc_applied[body, 1] = -force
    for _ in range(steps):
        assert sim.step()  # a released end is pulled away, not thrown unstable
    return bool(sim.data.eq_active[sim.handlers["0"]])


def test_the_pile_handler_lets_go_when_pulled_harder_than_its_hold():
    # forces of the order of the pull test's 0.2 N: a free end pulled with 2 N is thrown off at the 0.4 ms step
    assert not _pull_end0(hold=0.1, force=0.3)  # a finite clamp: the end slips out
    assert _pull_end0(hold=0.1, force=0.05)  # under its hold it keeps the end
    assert _pull_end0(hold=0.0, force=0.3)  # 0: it never lets go


def test_warp_points_and_tensions_read_every_warp_link():
    """The one-matrix warp sampler gives each warp's link ends (resampled where a warp has fewer links),
    and the tensions are the norms of each top pin's constraint force rows."""
    import mujoco

    s = Simulator(make_config())  # standard: 6-link target warps, 2-link neighbours
    for _ in range(50):
        mujoco.mj_step(s.model, s.data)
    d, m = s.data, s.warp_points_m
    pts = s.warp_points()
    for k, g in enumerate(s.warp_geoms):
        c, ax = d.geom_xpos[g], d.geom_xmat[g][:, 2::3] * s.warp_signs[k] * s.model.geom_size[g, 1][:, None]
        ends = np.vstack([c - ax, c[-1:] + ax[-1:]])
        src = np.linspace(0.0, 1.0, len(ends))
        want = np.stack([np.interp(np.linspace(0.0, 1.0, m), src, ends[:, i]) for i in range(3)], axis=1)
        np.testing.assert_allclose(pts[k], want, atol=1e-12)
    assert len(s.warp_geoms[0]) < m - 1  # a resampled neighbour warp was checked
    rows = d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    want = [np.linalg.norm(d.efc_force[rows][d.efc_id[rows] == eq]) for eq in s.pin_eqs]
    np.testing.assert_allclose(s.warp_tensions(), want, rtol=1e-12)
    np.testing.assert_allclose(s.warp_tensions(), s.cfg.warp.tension, rtol=0.05)
