"""Behaviour cloning into an SB3 PPO ``MlpPolicy``: a small torch loop, no ``imitation`` package.

:func:`clone` fits the actor of a PPO ``MlpPolicy`` (its MLP and action head: the Gaussian's mean) to the
labels of demonstrations (:class:`knotenv.learning.dart.Demos`) by mean squared error with Adam, on
observations normalized by the demos' own mean and std. The result is an ordinary SB3 PPO model plus a
``VecNormalize`` holding those statistics; :func:`save` writes ``model.zip``, ``vecnormalize.pkl`` and
``policy_meta.json``, which the evaluation harness and :func:`knotenv.policies.loading.load_policy` load like
any trained SB3 model, and which a PPO fine-tune starts from (:mod:`knotenv.training.trainer`).

The value head is left as SB3 initialised it (cloning says nothing about returns); the policy's log std
starts at ``log_std_init`` (near the demos' noise, so a fine-tune explores where the demos went).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from knotenv.atomic import atomic_write, write_json_atomic

ACTIVATIONS = ("relu", "tanh")


def policy_kwargs(net_arch, activation: str = "relu", log_std_init: float = math.log(0.02)) -> dict:
    """SB3 ``policy_kwargs`` of the cloned (and fine-tuned) ``MlpPolicy``: separate actor and critic MLPs."""
    import torch

    if activation not in ACTIVATIONS:
        raise ValueError(f"activation={activation!r} is not allowed; choose one of {list(ACTIVATIONS)}")
    arch = [int(n) for n in net_arch]
    act = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[activation]
    return {"net_arch": {"pi": arch, "vf": list(arch)}, "activation_fn": act, "log_std_init": float(log_std_init)}


class SpacesEnv(gym.Env):
    """An env that only carries the spaces: builds an SB3 model or ``VecNormalize`` without a simulation."""

    def __init__(self, observation_space, action_space):
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, True, False, {}


@dataclass
class BCConfig:
    """Hyper-parameters of the cloning loop (the probe's: 256-256 ReLU, Adam 1e-3, 200 epochs)."""

    epochs: int = 200
    learning_rate: float = 1e-3
    batch_size: int = 256
    net_arch: tuple = (256, 256)
    activation: str = "relu"
    log_std_init: float = math.log(0.02)
    clip_obs: float = 10.0
    seed: int = 0

    def check(self) -> None:
        if not (isinstance(self.epochs, int) and self.epochs >= 1):
            raise ValueError(f"epochs={self.epochs!r} must be an integer >= 1")
        if not (np.isfinite(self.learning_rate) and 0 < self.learning_rate <= 1):
            raise ValueError(f"learning_rate={self.learning_rate!r} must lie in (0, 1]")
        if not (isinstance(self.batch_size, int) and self.batch_size >= 1):
            raise ValueError(f"batch_size={self.batch_size!r} must be an integer >= 1")
        policy_kwargs(self.net_arch, self.activation, self.log_std_init)


def obs_normalizer(obs: np.ndarray, observation_space, action_space, clip_obs: float = 10.0):
    """A frozen ``VecNormalize`` whose observation statistics are the mean and variance of ``obs``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    vn = VecNormalize(
        DummyVecEnv([lambda: SpacesEnv(observation_space, action_space)]),
        training=False,
        norm_obs=True,
        norm_reward=False,
        clip_obs=clip_obs,
    )
    x = np.asarray(obs, dtype=np.float64)
    vn.obs_rms.mean = x.mean(axis=0)
    vn.obs_rms.var = x.var(axis=0)
    vn.obs_rms.count = float(len(x))
    return vn


def actor_mean(policy, obs_t):
    """The Gaussian's mean of an SB3 ``ActorCriticPolicy`` for a batch of (normalized) observations."""
    features = policy.extract_features(obs_t, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def clone(demos, observation_space, action_space, cfg: BCConfig | None = None, verbose: int = 0):
    """Fit a PPO ``MlpPolicy``'s actor to ``demos``. Returns ``(model, vecnormalize, info)``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    cfg = cfg or BCConfig()
    cfg.check()
    if len(demos.obs) < 1 or demos.obs.shape[0] != demos.actions.shape[0]:
        raise ValueError(
            f"demos need as many observations as labels, >= 1 (got {demos.obs.shape}, {demos.actions.shape})"
        )
    if demos.obs.shape[1:] != observation_space.shape or demos.actions.shape[1:] != action_space.shape:
        raise ValueError(
            f"demos of shapes {demos.obs.shape[1:]}/{demos.actions.shape[1:]} do not fit the spaces "
            f"{observation_space.shape}/{action_space.shape}"
        )
    t0 = time.perf_counter()
    vn = obs_normalizer(demos.obs, observation_space, action_space, cfg.clip_obs)
    venv = DummyVecEnv([lambda: SpacesEnv(observation_space, action_space)])
    kw = policy_kwargs(cfg.net_arch, cfg.activation, cfg.log_std_init)
    model = PPO("MlpPolicy", venv, policy_kwargs=kw, seed=cfg.seed, device="cpu", n_steps=64, batch_size=64)
    policy = model.policy
    x = torch.as_tensor(vn.normalize_obs(demos.obs).astype(np.float32))
    y = torch.as_tensor(np.asarray(demos.actions, dtype=np.float32))
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    opt = torch.optim.Adam(params, lr=cfg.learning_rate)
    gen = torch.Generator().manual_seed(cfg.seed)
    n, losses = len(x), []
    policy.train()
    for epoch in range(cfg.epochs):
        perm = torch.randperm(n, generator=gen)
        total = 0.0
        for i in range(0, n, cfg.batch_size):
            idx = perm[i : i + cfg.batch_size]
            loss = torch.nn.functional.mse_loss(actor_mean(policy, x[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        losses.append(total / n)
        if verbose and (epoch % 50 == 0 or epoch == cfg.epochs - 1):
            print(f"bc epoch {epoch + 1}/{cfg.epochs}: mse {losses[-1]:.5f}")
    policy.eval()
    info = {"samples": n, "epochs": cfg.epochs, "final_mse": losses[-1], "losses": losses}
    info["wall_s"] = time.perf_counter() - t0
    return model, vn, info


def save(model, vn, out_dir: str | Path, meta: dict | None = None) -> Path:
    """``model.zip``, ``vecnormalize.pkl`` and ``policy_meta.json`` in ``out_dir`` (loadable by the harness)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "vecnormalize.pkl", vn.save)  # stats first: a model.zip never exists without them
    atomic_write(out / "model.zip", model.save, suffix=".zip")
    meta = {"residual": None, "algo": "bc", "mode": "full", "normalize_obs": True, "obs_mode": "state", **(meta or {})}
    write_json_atomic(out / "policy_meta.json", meta)
    return out / "model.zip"


def read_meta(model_dir: str | Path) -> dict:
    p = Path(model_dir) / "policy_meta.json"
    return json.loads(p.read_text()) if p.is_file() else {}


__all__ = ["BCConfig", "SpacesEnv", "actor_mean", "clone", "obs_normalizer", "policy_kwargs", "save"]
