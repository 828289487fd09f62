"""Env contract: checkers, determinism, reward sum, bad input, instability, rendering."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import knotenv  # noqa: F401  (registers the ids)

FAST = dict(fidelity="fast")


@pytest.fixture
def env():
    e = gym.make("knotenv/SymmetricKnot-v0", **FAST)
    yield e
    e.close()


def test_gymnasium_check_env(env):
    check_env(env.unwrapped, skip_render_check=True)


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env as sb3_check

    e = gym.make("knotenv/AsymmetricKnot-v0", **FAST)
    sb3_check(e.unwrapped, warn=True)


def test_spaces_and_named_layout(env):
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    assert env.action_space.shape == (12,) and np.all(env.action_space.low == -1)
    assert obs.shape == env.observation_space.shape
    f = u.decode_obs(obs)
    assert np.allclose(f["yarn_keypoints"][0], u.yarn_points()[0], atol=1e-6)
    assert np.allclose(f["yarn_keypoints"][-1], u.yarn_points()[-1], atol=1e-6)
    tl, _ = u.target_warps
    assert np.allclose(f["warp_left"][0], u.warp_points()[tl][0], atol=1e-6)
    for key in ("knot_class", "wraps", "tails_between", "knot_holds", "is_success", "unstable", "sim_time"):
        assert key in info
    assert info["knot_holds"] is None and info["knot_class"] == "none"


def test_same_seed_same_trajectory_over_200_steps():
    def run(seed):
        e = gym.make("knotenv/SymmetricKnot-v0", randomize=2, **FAST)
        obs, _ = e.reset(seed=seed)
        rng = np.random.default_rng(7)
        out = [obs]
        for _ in range(200):
            obs, r, te, tr, _ = e.step(rng.uniform(-1, 1, 12).astype(np.float32))
            out.append(obs)
            if te or tr:
                obs, _ = e.reset()
        return np.array(out)

    a, b, c = run(3), run(3), run(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_reward_is_the_sum_of_its_named_terms(env):
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):
        _, r, te, tr, info = env.step(rng.uniform(-1, 1, 12).astype(np.float32))
        terms = info["reward_terms"]
        assert set(terms) == {"progress", "success", "tension", "action", "failure"}
        assert r == pytest.approx(sum(terms.values()), abs=1e-12)
        if te or tr:
            break


@pytest.mark.parametrize("bad", [np.full(12, np.nan), np.zeros(11), np.full(12, 1.5), np.full(12, np.inf)])
def test_bad_actions_are_refused(env, bad):
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(bad)


def test_bad_make_arguments_are_refused():
    with pytest.raises(ValueError, match="randomize"):
        gym.make("knotenv/SymmetricKnot-v0", randomize=4)
    from knotenv.config import ConfigError

    with pytest.raises(ConfigError, match="warp.tension"):
        gym.make("knotenv/SymmetricKnot-v0", config={"warp.tension": -5})


def test_instability_ends_the_episode_and_reset_recovers(env):
    env.reset(seed=0)
    env.unwrapped.sim.data.qvel[:] = 1e9  # a blow-up, as from a bad parameter set
    obs, r, te, tr, info = env.step(np.zeros(12, dtype=np.float32))
    assert tr and info["unstable"] and np.all(np.isfinite(obs)) and np.isfinite(r)
    obs, info = env.reset(seed=0)
    assert not info["unstable"]
    obs, r, te, tr, info = env.step(np.zeros(12, dtype=np.float32))
    assert not info["unstable"] and np.all(np.isfinite(obs))


def test_randomization_changes_the_scene_within_its_ranges():
    e = gym.make("knotenv/SymmetricKnot-v0", randomize=2, **FAST)
    pitches = []
    for s in range(4):
        e.reset(seed=s)
        pitches.append(e.unwrapped.cfg.warp.pitch)
    nominal = e.unwrapped.base_cfg.warp.pitch
    assert len(set(pitches)) == 4
    assert all(abs(p / nominal - 1) <= 0.12 + 1e-9 for p in pitches)


def test_time_limit_truncates():
    e = gym.make("knotenv/SymmetricKnot-v0", config={"task.time_limit": 0.5}, **FAST)
    e.reset(seed=0)
    for _i in range(100):
        _, _, te, tr, info = e.step(np.zeros(12, dtype=np.float32))
        if te or tr:
            break
    assert tr and not te and info["failure_reason"] == "time limit"
    assert info["sim_time"] == pytest.approx(0.5, abs=e.unwrapped.dt)


def test_render_rgb_array_headless():
    from tests.conftest import offscreen_gl_error

    if (why := offscreen_gl_error()) is not None:
        pytest.skip(f"offscreen rendering unavailable: {why}")
    e = gym.make("knotenv/SymmetricKnot-v0", render_mode="rgb_array", **FAST)
    e.reset(seed=0)
    img = e.render()
    assert img.shape == (480, 640, 3) and img.std() > 1.0
    e.close()


def test_observation_layout_follows_the_actuator_and_grasp_lists(env):
    from knotenv.envs.observation import make_layout
    from knotenv.sim.scene import GRASPS

    u = env.unwrapped
    n = len(u.actuators)
    size = lambda lay, k: lay[k].stop - lay[k].start  # noqa: E731
    assert size(u.obs_layout, "joint_pos") == size(u.obs_layout, "joint_vel") == n == env.action_space.shape[0]
    assert size(u.obs_layout, "grip_state") == len(GRASPS)
    grown = make_layout(n + 1, len(GRASPS), 9, 5)  # one more drive shifts every later field, nothing overlaps
    assert (
        size(grown, "joint_pos") == n + 1 and grown["yarn_keypoints"].start == u.obs_layout["yarn_keypoints"].start + 2
    )
    spans = sorted((s.start, s.stop) for s in grown.values())
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:], strict=False))


def test_the_public_actuator_description_maps_actions_to_si_targets(env):
    u = env.unwrapped
    acts = {a.name: a for a in u.actuators}
    assert acts["finger_l_rot"].unit == "rad" and acts["arm_z"].unit == "m" and acts["pile_grip"].kind == "grip"
    home = np.array([a.home for a in u.actuators])
    np.testing.assert_allclose(u.action_to_ctrl(u.ctrl_to_action(home)), home, atol=1e-12)
    a = np.zeros(len(u.actuators))
    a[list(acts).index("finger_grip")] = 1.0  # +1 closes: the jaw's low end
    assert u.action_to_ctrl(a)[list(acts).index("finger_grip")] == acts["finger_grip"].low
