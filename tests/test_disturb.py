"""Level 3 (randomize=3): level 2 plus keypoint noise, actuator delay and grasp slip, each shown to act."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from knotenv.config import ConfigError
from knotenv.envs.disturb import KEYPOINT_FIELDS, slip_anchor
from knotenv.policies.loading import scripted_policy

ENV = "knotenv/SymmetricKnot-v0"
OFF = {"disturb.keypoint_noise": 0.0, "disturb.delay_steps": 0, "disturb.slip_prob": 0.0}


def _play(level: int, config: dict | None, steps: int, seed: int = 7):
    env = gym.make(ENV, randomize=level, fidelity="fast", config=config)
    pol = scripted_policy("symmetric", env)
    obs, _ = env.reset(seed=seed)
    pol.reset()
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(pol.predict(obs)[0])
        out.append(obs)
    return env, np.array(out)


def test_level_3_without_disturbances_is_level_2():
    _, l2 = _play(2, None, 30)
    _, l3 = _play(3, OFF, 30)
    assert np.array_equal(l2, l3)


def test_keypoint_noise_moves_only_the_keypoints_by_sigma():
    env, l2 = _play(2, None, 0)
    _, noisy = _play(3, {**OFF, "disturb.keypoint_noise": 0.7e-3}, 0)
    layout = env.unwrapped.obs_layout
    diff = noisy[0] - l2[0]
    keys = np.concatenate([diff[layout[f]] for f in KEYPOINT_FIELDS])
    rest = np.concatenate([diff[s] for f, s in layout.items() if f not in KEYPOINT_FIELDS])
    assert np.all(rest == 0.0)
    assert 0.45 < keys.std() < 1.0 and np.all(keys != 0.0)  # mm: sigma 0.7 over 57 coordinates
    _, again = _play(3, {**OFF, "disturb.keypoint_noise": 0.7e-3}, 20)
    _, same = _play(3, {**OFF, "disturb.keypoint_noise": 0.7e-3}, 20)
    assert np.array_equal(again, same)  # same seed, same noise


def test_actuator_delay_holds_the_targets_back():
    env = gym.make(ENV, randomize=3, fidelity="fast", config={**OFF, "disturb.delay_steps": 2})
    u = env.unwrapped
    env.reset(seed=1)
    home = u.sim.data.ctrl[u.sim.act_ids].copy()
    acts = [np.full(12, v, np.float32) for v in (0.1, -0.2, 0.3)]
    sent = []
    for a in acts:
        env.step(a)
        sent.append(u.actions.target.copy())  # what the policy commanded this step
    applied = u.sim.data.ctrl[u.sim.act_ids]
    assert np.allclose(applied, np.clip(sent[0], u.sim.ctrl_lo, u.sim.ctrl_hi))  # three steps on: the first
    env.reset(seed=1)
    env.step(acts[0])
    assert np.allclose(u.sim.data.ctrl[u.sim.act_ids], home)  # the first steps hold still
    plain = gym.make(ENV, randomize=3, fidelity="fast", config=OFF)
    plain.reset(seed=1)
    plain.step(acts[0])
    p = plain.unwrapped
    assert np.allclose(p.sim.data.ctrl[p.sim.act_ids], np.clip(p.actions.target, p.sim.ctrl_lo, p.sim.ctrl_hi))


def _first_grasp(slip_prob: float):
    env = gym.make(ENV, randomize=3, fidelity="fast", config={**OFF, "disturb.slip_prob": slip_prob})
    u = env.unwrapped
    pol = scripted_policy("symmetric", env)
    obs, _ = env.reset(seed=2)
    pol.reset()
    for _ in range(200):
        obs, *_ = env.step(pol.predict(obs)[0])
        on = [i for i, (eq, *_r) in enumerate(u.sim.grasps.values()) if u.sim.data.eq_active[eq]]
        if on:
            eq, _site, _jaw, end = list(u.sim.grasps.values())[on[0]]
            return u, float(np.linalg.norm(u.sim.model.eq_data[eq, 0:3] - u.sim.model.site_pos[end]))
    raise AssertionError("no grasp closed")


def test_a_slipped_grasp_holds_the_yarn_further_in():
    u, moved = _first_grasp(1.0)
    assert u._disturb.slips >= 1 and moved == pytest.approx(1e-3, rel=1e-9)
    u, moved = _first_grasp(0.0)
    assert u._disturb.slips == 0 and moved == 0.0
    m = u.sim.model
    eq, _site, _jaw, end = u.sim.grasps["grasp_l"]
    assert m.eq_obj1id[eq] == m.site_bodyid[end]  # the anchor moved is the one on the yarn
    half = slip_anchor(m, eq, end, 1.0)  # at most to the end segment's middle
    assert 0 < half < 0.02


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("disturb.keypoint_noise", 0.01, r"disturb.keypoint_noise=0.01 is out of range; allowed \[0.0, 0.005\]"),
        ("disturb.delay_steps", -1, r"disturb.delay_steps=-1 is out of range; allowed \[0, 20\]"),
        ("disturb.slip_prob", 1.5, r"disturb.slip_prob=1.5 is out of range; allowed \[0.0, 1.0\]"),
        ("disturb.slip_distance", -1e-3, r"disturb.slip_distance=-0.001 is out of range; allowed \[0.0, 0.005\]"),
    ],
)
def test_bad_disturbances_are_refused(key, value, match):
    with pytest.raises(ConfigError, match=match):
        gym.make(ENV, randomize=3, config={key: value})


def test_clean_obs_is_the_observation_without_the_tracker_noise():
    env, l2 = _play(2, None, 0)
    assert np.array_equal(env.unwrapped.clean_obs, l2[0])  # no noise below level 3: the same observation
    env3, noisy = _play(3, {**OFF, "disturb.keypoint_noise": 0.7e-3}, 0)
    assert np.array_equal(env3.unwrapped.clean_obs, l2[0])  # what the sim holds, before the tracker's noise
    assert not np.array_equal(noisy[0], l2[0])


def test_a_privileged_teacher_acts_on_the_clean_observation():
    from knotenv.learning.dart import PrivilegedExpert

    seen = []

    class Recorder:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            seen.append(np.array(obs))
            return np.zeros(env.action_space.shape, dtype=np.float32), state

    env = gym.make(ENV, randomize=3, fidelity="fast", config={**OFF, "disturb.keypoint_noise": 0.7e-3})
    obs, _ = env.reset(seed=7)
    PrivilegedExpert(Recorder(), env).predict(obs)
    assert np.array_equal(seen[0], env.unwrapped.clean_obs) and not np.array_equal(seen[0], obs)
