"""The async rollout's numpy actor against SB3's torch forward (unit)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from knotenv.training.numpy_actor import NumpyActor, supports


class _Box(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (88,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (12,), np.float32)

    def reset(self, seed=None, options=None):
        return np.zeros(88, np.float32), {}

    def step(self, action):
        return np.zeros(88, np.float32), 0.0, False, False, {}


def _policy(use_sde: bool = False, **kw):
    kw = {"net_arch": {"pi": [128, 128], "vf": [128, 128]}, "log_std_init": -1.6, **kw}
    model = PPO("MlpPolicy", _Box(), policy_kwargs=kw, use_sde=use_sde, seed=0, device="cpu")
    th.manual_seed(0)
    with th.no_grad():  # weights off their initial scale, so a wrong layer order or transpose would show
        for p in model.policy.parameters():
            p.add_(0.3 * th.randn_like(p))
    return model.policy


@pytest.mark.parametrize("activation", [th.nn.Tanh, th.nn.ReLU])
def test_numpy_actor_matches_the_torch_forward(activation):
    policy = _policy(activation_fn=activation)
    actor = NumpyActor(policy)
    rng = np.random.default_rng(1)
    for _ in range(5):
        obs = rng.normal(size=88).astype(np.float32) * 3
        eps = rng.standard_normal(12)
        action, value, log_prob = actor.act(obs, eps)
        with th.no_grad():
            t_obs = th.as_tensor(obs[None])
            dist = policy.get_distribution(t_obs)
            mean = dist.distribution.mean.numpy()[0]
            np.testing.assert_allclose(action, mean + np.exp(policy.log_std.numpy()) * eps, rtol=1e-5, atol=1e-5)
            assert value == pytest.approx(float(policy.predict_values(t_obs)[0, 0]), rel=1e-5, abs=1e-5)
            t_lp = float(dist.log_prob(th.as_tensor(action[None])))
        # torch's is of the float32-rounded action (its error grows with |mean|), the actor's of eps itself
        assert log_prob == pytest.approx(t_lp, abs=1e-3)


def test_numpy_actor_refuses_what_it_does_not_reproduce():
    policy = _policy(use_sde=True)
    assert not supports(policy)
    with pytest.raises(ValueError, match="NumpyActor covers"):
        NumpyActor(policy)
    assert supports(_policy())


def test_numpy_actor_is_a_snapshot():
    """The copy keeps the weights of when it was taken (the rollout's), not the live ones."""
    policy = _policy()
    actor = NumpyActor(policy)
    obs = np.ones(88, np.float32)
    before = actor.mean_value(obs)
    with th.no_grad():
        policy.action_net.bias.add_(1.0)
    assert np.array_equal(actor.mean_value(obs)[0], before[0])
    assert not np.allclose(NumpyActor(policy).mean_value(obs)[0], before[0])
