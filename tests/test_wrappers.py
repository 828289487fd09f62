"""ResidualAction: the env receives clip(base + scale * a, -1, 1), base computed from the last observation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.envs.wrappers import ResidualAction
from knotenv.policies.loading import load_policy
from knotenv.policies.scripted import SymmetricKnotPolicy

SHORT = {"task.time_limit": 0.5}  # 50 steps: enough to leave the first phases, cheap


def make_env():
    return gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=dict(SHORT))


class Spy(gym.Wrapper):
    """Records the actions the inner env receives."""

    def __init__(self, env):
        super().__init__(env)
        self.received = []

    def step(self, action):
        self.received.append(np.array(action, dtype=np.float64))
        return self.env.step(action)


class StubBase:
    """A fixed base action; remembers the observations it was asked about and its resets."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)
        self.seen = []
        self.resets = 0

    def reset(self):
        self.resets += 1

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.seen.append(np.array(obs))
        return self.action.copy(), state


def test_scale_zero_reproduces_the_base_policy_exactly():
    ref_env = make_env()
    ref = SymmetricKnotPolicy(ref_env)
    inner = make_env()
    env = ResidualAction(inner, load_policy("scripted-symmetric", inner), scale=0.0)
    rng = np.random.default_rng(0)
    obs_ref, _ = ref_env.reset(seed=3)
    obs, _ = env.reset(seed=3)
    ref.reset()
    n = 0
    while True:
        a_ref, _ = ref.predict(obs_ref)
        obs_ref, r_ref, te_ref, tr_ref, _ = ref_env.step(a_ref)
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 12))  # any residual: scale 0 ignores it
        np.testing.assert_array_equal(info["env_action"], a_ref)
        np.testing.assert_array_equal(obs, obs_ref)
        assert r == r_ref
        n += 1
        if te or tr:
            assert (te, tr) == (te_ref, tr_ref)
            break
    assert n >= 40


def test_env_action_is_clipped_base_plus_scaled_residual():
    base = StubBase(np.linspace(-0.95, 0.95, 12))
    spy = Spy(make_env())
    env = ResidualAction(spy, base, scale=0.5)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(5):
        a = rng.uniform(-1, 1, 12)
        expected = np.clip(base.action.astype(np.float64) + 0.5 * a, -1.0, 1.0)
        obs_next, *_, info = env.step(a)
        np.testing.assert_allclose(spy.received[-1], expected, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(base.seen[-1], obs)  # the base saw the observation before the step
        np.testing.assert_allclose(info["base_action"], base.action)
        obs = obs_next
    sent = np.array(spy.received)
    assert np.any(np.abs(sent) == 1.0)  # some sums fell outside [-1, 1] and were clipped
    assert sent.min() >= -1.0 and sent.max() <= 1.0


def test_scripted_base_with_scale():
    scale = 0.3
    spy = Spy(make_env())
    env = ResidualAction(spy, load_policy("scripted-symmetric", spy), scale=scale)
    twin = SymmetricKnotPolicy(make_env())  # the same scripted policy, queried on the same observations
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(2)
    for _ in range(20):
        a = rng.uniform(-1, 1, 12)
        b, _ = twin.predict(obs)
        obs, *_, info = env.step(a)
        np.testing.assert_allclose(info["base_action"], b, atol=1e-7)
        np.testing.assert_allclose(spy.received[-1], np.clip(np.asarray(b, np.float64) + scale * a, -1, 1), atol=1e-6)


def test_reset_resets_the_base_and_residual_is_clipped():
    base = StubBase(np.zeros(12))
    spy = Spy(make_env())
    env = ResidualAction(spy, base, scale=0.1)
    env.reset(seed=0)
    env.reset(seed=1)
    assert base.resets == 2
    env.step(np.full(12, 5.0))  # out-of-range residual: clipped to 1 before scaling
    np.testing.assert_allclose(spy.received[-1], np.full(12, 0.1), atol=1e-12)
    assert env.action_space.shape == (12,) and env.action_space.low.min() == -1.0


def test_bad_arguments_are_refused():
    e = make_env()
    base = load_policy("scripted-symmetric", e)
    with pytest.raises(ValueError, match="scale"):
        ResidualAction(e, base, -0.1)
    with pytest.raises(TypeError, match="predict"):
        ResidualAction(e, object(), 0.2)
    with pytest.raises(TypeError, match="predict"):
        ResidualAction(e, "scripted-symmetric", 0.2)  # names are resolved by policies.loading, not here
    env = ResidualAction(e, base, 0.2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))
