"""Turn a policy *spec* string into an object with SB3's ``predict``.

A spec is one of :func:`builtin_names` (``scripted-<knot>`` for every knot in the
catalog, and ``random``) or a path to an SB3 ``.zip`` (PPO or SAC).
Next to a zip may sit

* ``vecnormalize.pkl`` or ``<stem>_vecnormalize.pkl``: the observation
  statistics of a ``VecNormalize`` used in training; observations are then
  normalized the same way before the model sees them;
* ``policy_meta.json`` or ``<stem>_policy_meta.json``, e.g.
  ``{"residual": {"base": "scripted-symmetric", "scale": 0.2}}``: the model was
  trained through ``knotenv.envs.wrappers.ResidualAction``, so the loaded policy
  returns ``clip(base_action + scale * model_action, -1, 1)`` exactly as that
  wrapper does.
* with ``"obs_mode": "pixels" | "state+pixels"`` (and ``"pixels"``, the camera
  config) in the meta, the model sees camera images: in an env of that mode it
  takes the env's observations as they are; in a state env (the evaluation
  harness) it renders them itself from that env (:mod:`knotenv.envs.pixels`),
  so every policy is evaluated on the same env and the same physics.
* with ``"obs_history": k`` in the meta, the model sees the last ``k`` state observations concatenated, oldest
  first (:mod:`knotenv.policies.history`); the loaded policy keeps that window itself.

Stable-Baselines3 is imported only when a zip is loaded (it pulls in torch).
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from knotenv.knots import catalog
from knotenv.policies.base import RANDOM, RandomPolicy, episode_starts, forward
from knotenv.policies.history import ObservationHistory, check_history, history_space


def builtin_names() -> list[str]:
    """Every built-in policy name: each catalogued knot's scripted plan, then ``random``."""
    return [s.policy_name for s in catalog.specs()] + [RANDOM]


def scripted_names() -> list[str]:
    """The scripted knot policies (the residual base policies)."""
    return [s.policy_name for s in catalog.specs()]


def scripted_policy(knot: str, env):
    """The scripted plan of catalogued knot ``knot``, acting in ``env`` (its ``plan`` is ``module:Class``)."""
    module, cls = catalog.get(knot).plan.split(":")
    return getattr(importlib.import_module(module), cls)(env)


def _allowed() -> str:
    return f"one of {builtin_names()} or a path to an SB3 .zip"


def check_spec(spec: str) -> None:
    """Raise ``ValueError`` for a spec that cannot name a policy, without loading anything."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"policy spec {spec!r} is not allowed; give {_allowed()}")
    if spec in builtin_names():
        return
    if not spec.endswith(".zip"):
        raise ValueError(f"policy spec {spec!r} is not allowed; give {_allowed()}")
    if not Path(spec).is_file():
        raise ValueError(f"policy spec {spec!r}: no such file (give {_allowed()})")


def _sidecar(zip_path: Path, name: str) -> Path | None:
    for cand in (zip_path.with_name(f"{zip_path.stem}_{name}"), zip_path.with_name(name)):
        if cand.is_file():
            return cand
    return None


class _SpacesEnv(gym.Env):
    """Stand-in env carrying only the spaces, so ``VecNormalize.load`` never touches the real env."""

    def __init__(self, observation_space, action_space):
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, True, False, {}


class LoadedPolicy:
    """An SB3 model plus optional observation normalization and residual base policy."""

    def __init__(
        self, model, name: str, obs_norm=None, base=None, scale: float = 1.0, pixels=None, env=None, history=None
    ):
        self.model = model
        self.name = name
        self.obs_norm = obs_norm
        self.base = base
        self.scale = float(scale)
        self.pixels = pixels  # a PixelObservations rendering for the model from a state env, or None
        self.env = env
        self.history = history  # an ObservationHistory when the model sees the last k state observations
        self._fresh = True

    def reset(self):
        self._fresh = True
        forward((self.history, self.base), "reset")

    def seed_episode(self, episode_seed: int) -> None:
        forward((self.base,), "seed_episode", episode_seed)

    def _starts(self, episode_start) -> bool:
        """Whether this step begins an episode (the first since :meth:`reset`, or ``episode_start`` says so)."""
        start, self._fresh = self._fresh or episode_starts(episode_start), False
        return start

    def _model_input(self, obs, episode_start):
        """(what the model sees, before normalization; the raw state vector for the base)."""
        if self.pixels is not None:
            raw = np.asarray(obs, dtype=np.float32)
            return self.pixels.observe(raw, reset=self._starts(episode_start)), raw
        if isinstance(obs, dict):
            return obs, np.asarray(obs["state"], dtype=np.float32)
        if getattr(getattr(self.env, "unwrapped", None), "obs_mode", "state") == "pixels":
            from knotenv.envs.pixels import state_part

            return obs, state_part(self.env, obs)
        raw = np.asarray(obs, dtype=np.float32)
        if self.history is not None:
            return self.history(raw, self._starts(episode_start)), raw
        return raw, raw

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        x, raw = self._model_input(obs, episode_start)
        if self.obs_norm is not None:
            x = self.obs_norm.normalize_obs(x)
            x = x if isinstance(x, dict) else x.astype(np.float32)
        action, state = self.model.predict(x, state=state, episode_start=episode_start, deterministic=deterministic)
        if self.base is None:
            return action, state
        base_action, _ = self.base.predict(raw, episode_start=episode_start, deterministic=True)
        # exactly knotenv.envs.wrappers.ResidualAction: clip(clip(base) + scale * clip(a_res, -1, 1), -1, 1)
        base_action = np.clip(np.asarray(base_action, dtype=np.float64), -1.0, 1.0)
        residual = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return np.clip(base_action + self.scale * residual, -1.0, 1.0).astype(np.float32), state


def _load_sb3(path: Path):
    from stable_baselines3 import PPO, SAC

    try:
        return PPO.load(str(path), device="cpu")
    except Exception as ppo_err:  # not a PPO archive: try SAC, report both if neither fits
        try:
            return SAC.load(str(path), device="cpu")
        except Exception as sac_err:
            raise ValueError(f"{path} is neither a PPO nor a SAC archive (PPO: {ppo_err}; SAC: {sac_err})") from None


def _read_meta(path: Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    meta = json.loads(path.read_text())
    if not isinstance(meta, dict):
        raise ValueError(f"{path} must hold a JSON object")
    return meta


def _load_zip(spec: str, env, seed: int) -> LoadedPolicy:
    path = Path(spec)
    model = _load_sb3(path)
    meta = _read_meta(_sidecar(path, "policy_meta.json"))
    pixels = _policy_pixels(meta, env)
    k = check_history(meta.get("obs_history", 1))
    history = ObservationHistory(k) if k > 1 else None
    if history is not None and pixels is not None:
        raise ValueError(f"policy_meta.json next to {spec}: obs_history applies to state observations only")
    obs_norm = None
    norm_path = _sidecar(path, "vecnormalize.pkl")
    if norm_path is not None:
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        space = env.observation_space if pixels is None else pixels.observation_space
        spaces = (space if history is None else history_space(space, k), env.action_space)
        obs_norm = VecNormalize.load(str(norm_path), DummyVecEnv([lambda: _SpacesEnv(*spaces)]))
        obs_norm.training = False
        obs_norm.norm_reward = False
    base, scale = None, 1.0
    residual = meta.get("residual")
    if residual is not None:
        if not isinstance(residual, dict) or "base" not in residual or "scale" not in residual:
            raise ValueError(
                f"policy_meta.json next to {spec}: 'residual' must look like "
                f'{{"base": "scripted-symmetric", "scale": 0.2}}, got {residual!r}'
            )
        if residual["base"] not in builtin_names():
            raise ValueError(
                f"policy_meta.json next to {spec}: residual base {residual['base']!r} must be one of {builtin_names()}"
            )
        base = load_policy(residual["base"], env, seed)
        scale = float(residual["scale"])
    return LoadedPolicy(model, spec, obs_norm=obs_norm, base=base, scale=scale, pixels=pixels, env=env, history=history)


def _policy_pixels(meta: dict[str, Any], env):
    """A renderer of the model's camera images when the model wants them and ``env`` gives only the state."""
    mode = meta.get("obs_mode", "state")
    if mode == "state" or getattr(env.unwrapped, "obs_mode", "state") == mode:
        return None
    from knotenv.envs.pixels import PixelObservations

    if getattr(env.unwrapped, "obs_mode", "state") != "state":
        raise ValueError(f"the model wants obs_mode={mode!r}; give it a state env or an env of that mode")
    return PixelObservations(env.unwrapped, mode, meta.get("pixels"), env.observation_space)


def load_policy(spec: str, env, seed: int = 0):
    """A policy with SB3's ``predict`` (and ``.name == spec``) acting in ``env``.

    Scripted policies read the env's named observation layout, so ``env`` must be
    the env the policy will act in. Raises ``ValueError`` for an unknown spec.
    """
    check_spec(spec)
    knot = catalog.by_policy_name(spec)
    if knot is not None:
        policy = scripted_policy(knot.name, env)
    elif spec == RANDOM:
        policy = RandomPolicy(env, seed)
    else:
        return _load_zip(spec, env, seed)
    policy.name = spec
    return policy
