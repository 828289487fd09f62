"""Action modes (absolute, delta, slew limit) and the learning observation fields (issue #15)."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.config import ConfigError
from knotenv.envs.actions import DeltaFromAbsolute, speeds
from knotenv.envs.knot import knot_task
from knotenv.eval.episode import run_episode
from knotenv.policies.loading import load_policy
from knotenv.sim.actuators import from_action
from knotenv.sim.scene import GRASPS

ENV = "knotenv/SymmetricKnot-v0"


def make(mode=None, **config):
    kw = {} if mode is None else {"action_mode": mode}
    return gym.make(ENV, fidelity="fast", config=config or None, **kw)


def ctrl(env):
    u = knot_task(env)
    return u.sim.data.ctrl[u.sim.act_ids].copy()


def test_absolute_is_the_default_and_maps_the_range():
    env = make()
    u = knot_task(env)
    env.reset(seed=0)
    assert u.action_mode == "absolute"
    a = np.linspace(-1, 1, 12).astype(np.float32)
    env.step(a)
    np.testing.assert_array_equal(ctrl(env), from_action(u.actuators, a.astype(np.float64)))


def test_delta_mode_holds_at_zero_and_moves_at_most_speed_times_dt():
    env = make("delta")
    u = knot_task(env)
    env.reset(seed=0)
    home = u.sim.ctrl_default.copy()
    for _ in range(3):
        env.step(np.zeros(12, np.float32))
    np.testing.assert_allclose(ctrl(env), home, atol=0)
    env.reset(seed=0)
    env.step(np.ones(12, np.float32))
    step = speeds(u.actuators, u.cfg.action) * u.dt
    sign = np.array([-1.0 if a.closes_at_low else 1.0 for a in u.actuators])
    lo, hi = u.sim.ctrl_lo, u.sim.ctrl_hi
    np.testing.assert_allclose(ctrl(env), np.clip(home + sign * step, lo, hi), rtol=0, atol=1e-15)
    assert ctrl(env)[[a.name for a in u.actuators].index("finger_grip")] < home[9]  # +1 closes the grip
    for _ in range(300):  # the targets stay inside the range
        env.step(np.ones(12, np.float32))
    assert np.all(ctrl(env) >= lo) and np.all(ctrl(env) <= hi)
    assert np.isclose(ctrl(env)[0], hi[0])  # arm_x reached its end of travel, clipped
    env.reset(seed=0)
    np.testing.assert_array_equal(u.actions.target, home)  # reset returns to the home targets


def test_delta_speed_field_has_its_effect():
    slow = make("delta", **{"action.arm_speed": 0.01})
    fast = make("delta")
    for env in (slow, fast):
        env.reset(seed=0)
        env.step(np.ones(12, np.float32))
    d_slow = ctrl(slow)[0] - knot_task(slow).sim.ctrl_default[0]
    d_fast = ctrl(fast)[0] - knot_task(fast).sim.ctrl_default[0]
    default = knot_task(fast).cfg.action.arm_speed
    assert default > 0.01 and np.isclose(d_slow, 0.01 * knot_task(slow).dt)
    assert np.isclose(d_fast, default * knot_task(fast).dt)


def test_finger_rotation_speed_field_has_its_effect():
    """action.finger_rot_speed bounds the finger rotations' target step (the new plan needs 8 rad/s at level 2)."""
    slow = make("delta", **{"action.finger_rot_speed": 1.0})
    fast = make("delta")
    i = [a.name for a in knot_task(fast).actuators].index("finger_l_rot")
    for env in (slow, fast):
        env.reset(seed=0)
        env.step(np.ones(12, np.float32))
    d_slow = ctrl(slow)[i] - knot_task(slow).sim.ctrl_default[i]
    d_fast = ctrl(fast)[i] - knot_task(fast).sim.ctrl_default[i]
    default = knot_task(fast).cfg.action.finger_rot_speed
    assert default > 1.0 and np.isclose(d_slow, 1.0 * knot_task(slow).dt)
    assert np.isclose(d_fast, default * knot_task(fast).dt)


def test_slew_limit_bounds_absolute_target_steps():
    env = make(**{"action.slew_limit": True})
    u = knot_task(env)
    env.reset(seed=0)
    env.step(np.ones(12, np.float32))
    step = speeds(u.actuators, u.cfg.action) * u.dt
    assert np.all(np.abs(ctrl(env) - u.sim.ctrl_default) <= step + 1e-15)
    goal = from_action(u.actuators, np.ones(12))
    for _ in range(200):
        env.step(np.ones(12, np.float32))
    np.testing.assert_allclose(ctrl(env), goal, atol=1e-12)  # it gets there, only slower


def test_bad_action_mode_names_the_argument_and_field():
    with pytest.raises(ValueError, match="action_mode='fast'"):
        gym.make(ENV, action_mode="fast")
    with pytest.raises(ConfigError, match="action.mode"):
        gym.make(ENV, config={"action.mode": "velocity"})
    with pytest.raises(ConfigError, match=r"action.arm_speed.*allowed"):
        gym.make(ENV, config={"action.arm_speed": 5.0})


def test_config_field_and_kwarg_select_the_mode_and_loom_passes_it_through():
    assert knot_task(make(**{"action.mode": "delta"})).action_mode == "delta"
    assert (
        knot_task(gym.make(ENV, fidelity="fast", config={"action.mode": "delta"}, action_mode="absolute")).action_mode
        == "absolute"
    )
    loom = gym.make("knotenv/LoomCycle-v0", pattern="star", rows=1, knots=1, fidelity="fast", action_mode="delta")
    assert knot_task(loom).action_mode == "delta"


def test_scripted_plan_replays_in_delta_mode():
    """The drive speeds are the scripted plan's: converted to target steps it does what the absolute plan does."""
    absolute = make("absolute")
    ref = run_episode(absolute, load_policy("scripted-symmetric", absolute), seed=0)
    env = make("delta")
    ep = run_episode(env, DeltaFromAbsolute(load_policy("scripted-symmetric", env), knot_task(env)), seed=0)
    assert ep.info["knot_holds"] is not None  # the pull test ran: the plan tied a knot the env would test
    assert (ep.steps, ep.success, ep.info["failure_reason"]) == (ref.steps, ref.success, ref.info["failure_reason"])


def test_learning_obs_fields_are_appended_and_right():
    plain, env = make(), make(**{"task.learning_obs": True})
    u0, u = knot_task(plain), knot_task(env)
    n0 = plain.observation_space.shape[0]
    assert all(u.obs_layout[k] == v for k, v in u0.obs_layout.items())  # old slices unchanged
    assert min(u.obs_layout[k].start for k in ("ctrl_target", "ends_to_grippers", "ends_to_gap")) == n0
    obs0, _ = plain.reset(seed=1)
    obs, _ = env.reset(seed=1)
    np.testing.assert_array_equal(obs[:n0], obs0)
    d, m, x = u.decode_obs(obs), u.sim.model, u.sim.data
    site = lambda n: x.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)]  # noqa: E731
    grips = {"grasp_l": "weaver/finger_l_grip", "grasp_r": "weaver/finger_r_grip", "pile_0": "weaver/pile_grip"}
    grips["pile_1"] = "weaver/pile_grip"
    ends = {"grasp_l": "yarn/end0", "grasp_r": "yarn/end1", "pile_0": "yarn/end0", "pile_1": "yarn/end1"}
    for i, (name, *_) in enumerate(GRASPS):
        np.testing.assert_allclose(d["ends_to_grippers"][i], site(ends[name]) - site(grips[name]), atol=1e-6)
    # at rest the target warps stand straight at x = -+pitch/2, so the gap centre is the knot site
    np.testing.assert_allclose(d["ends_to_gap"][0], site("yarn/end0") - u.knot_site, atol=2e-5)
    np.testing.assert_allclose(d["ends_to_gap"][1], site("yarn/end1") - u.knot_site, atol=2e-5)
    np.testing.assert_allclose(d["ctrl_target"], u.sim.ctrl_default, atol=1e-9)
    # once the fingers hold the ends, their end-to-gripper vectors are (nearly) zero; the targets track ctrl
    pol = load_policy("scripted-symmetric", env)
    pol.reset()
    for _ in range(40):
        a, _ = pol.predict(obs)
        obs, *_ = env.step(a)
    d = u.decode_obs(obs)
    assert d["grip_state"][0] and d["grip_state"][1]
    assert np.linalg.norm(d["ends_to_grippers"][:2], axis=1).max() < u.cfg.weaver.grip_capture
    np.testing.assert_allclose(d["ctrl_target"], ctrl(env), atol=1e-9)
