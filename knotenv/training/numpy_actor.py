"""A numpy copy of SB3's MLP actor-critic: the async rollout's per-step action, value and log-probability.

An async rollout's column is played in the sub-env's worker process (:mod:`knotenv.training.worker_rollout`),
one observation at a time. A torch forward of one observation cost **0.75 ms of CPU per call** there (with
cold caches between the env's steps; 0.2 ms in a hot loop), so :class:`NumpyActor` copies the policy once
per rollout (flatten, two MLPs, the action and value heads, the state-independent log std; the weights are
frozen until the rollout's update) and evaluates it with a few numpy calls (0.08 ms). It pickles as plain
numpy, which is how the learner sends it to the workers.

The Gaussian draw is the caller's (:meth:`NumpyActor.act` takes the standard-normal ``eps``), and the
log-probability is the Normal's own formula at ``mean + std * eps``. :func:`supports` names the policies this
covers (SB3's ``MlpPolicy`` for Box actions, no gSDE, no squashing); async rollouts refuse the others.
"""

from __future__ import annotations

import math

import numpy as np
import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


_ACTIVATIONS = {th.nn.Tanh: np.tanh, th.nn.ReLU: _relu}  # module-level functions: the actor pickles
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def supports(policy) -> bool:
    """Whether :class:`NumpyActor` reproduces this policy's forward (else use the torch one)."""
    if type(policy) is not ActorCriticPolicy or policy.use_sde or policy.squash_output:
        return False
    if not isinstance(policy.action_dist, DiagGaussianDistribution):
        return False
    if not isinstance(policy.features_extractor, FlattenExtractor) or policy.activation_fn not in _ACTIVATIONS:
        return False
    nets = (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net)
    return all(isinstance(mod, (th.nn.Linear, policy.activation_fn)) for net in nets for mod in net)


def _layers(seq) -> list:
    """A Sequential of Linear and activation modules as [(W^T, b) or None for the activation]."""
    out = []
    for mod in seq:
        if isinstance(mod, th.nn.Linear):
            out.append((mod.weight.detach().cpu().numpy().T.copy(), mod.bias.detach().cpu().numpy().copy()))
        else:
            out.append(None)
    return out


class NumpyActor:
    """A numpy snapshot of an SB3 MLP actor-critic's weights (take a new one after every update)."""

    def __init__(self, policy):
        if not supports(policy):
            raise ValueError(f"NumpyActor covers SB3's MlpPolicy with a diagonal Gaussian, not {type(policy).__name__}")
        self._act_fn = _ACTIVATIONS[policy.activation_fn]
        self._pi = _layers(policy.mlp_extractor.policy_net)
        self._vf = _layers(policy.mlp_extractor.value_net)
        (self._a_w, self._a_b), (self._v_w, self._v_b) = _layers([policy.action_net, policy.value_net])
        self.log_std = policy.log_std.detach().cpu().numpy().astype(np.float32).copy()
        self.std = np.exp(self.log_std)
        self._log_norm = float(-(self.log_std.astype(np.float64).sum() + self.log_std.size * _HALF_LOG_2PI))

    def _mlp(self, layers, x):
        for layer in layers:
            x = self._act_fn(x) if layer is None else x @ layer[0] + layer[1]
        return x

    def mean_value(self, obs: np.ndarray) -> tuple[np.ndarray, float]:
        """The Gaussian's mean and the value of one flat float32 observation."""
        x = np.asarray(obs, dtype=np.float32).reshape(-1)
        mean = self._mlp(self._pi, x) @ self._a_w + self._a_b
        value = self._mlp(self._vf, x) @ self._v_w + self._v_b
        return mean, float(value[0])

    def act(self, obs: np.ndarray, eps: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Action ``mean + std * eps``, value and the action's log-probability, for one observation."""
        mean, value = self.mean_value(obs)
        action = (mean + self.std * np.asarray(eps, dtype=np.float32)).astype(np.float32)
        log_prob = self._log_norm - 0.5 * float(np.dot(eps, eps))
        return action, value, log_prob


__all__ = ["NumpyActor", "supports"]
