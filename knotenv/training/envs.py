"""Vectorized training/eval envs built from a :class:`~knotenv.training.config.TrainConfig`.

Per sub-env: ``gym.make`` (``obs_mode``/``pixels`` too in the pixel modes) → ``ResidualAction``
(residual mode) → SB3 ``Monitor`` (→ ``RolloutWorker`` for async rollouts' training envs);
then ``DummyVecEnv``/``SubprocVecEnv``/``RayVecEnv`` and optionally ``VecNormalize`` around
the whole vector. The residual base therefore sees raw observations while the
learned policy sees normalized ones.
"""

from __future__ import annotations

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from knotenv.configtree import to_dict
from knotenv.training.config import TrainConfig


def make_env(cfg: TrainConfig, fidelity: str, randomize: int, collector: bool = False) -> gym.Env:
    """One training or evaluation sub-env; ``collector``: wrapped to play async rollout columns itself."""
    import knotenv  # noqa: F401  (registers the env ids in a fresh subprocess)
    from knotenv.envs.wrappers import ResidualAction
    from knotenv.policies.loading import load_policy
    from knotenv.training.worker_rollout import RolloutWorker

    px = pixel_kwargs(cfg)
    env = gym.make(cfg.train.env_id, randomize=randomize, fidelity=fidelity, config=dict(cfg.env), **px)
    if cfg.train.mode == "residual":
        env = ResidualAction(env, load_policy(cfg.residual.base, env), cfg.residual.scale)
    env = Monitor(env)
    return RolloutWorker(env) if collector else env


def pixel_kwargs(cfg: TrainConfig) -> dict:
    """``obs_mode``/``pixels`` env kwargs for the pixel observation modes (none for ``state``)."""
    if cfg.train.obs_mode == "state":
        return {}
    return {"obs_mode": cfg.train.obs_mode, "pixels": to_dict(cfg.pixels)}


def _thunk(cfg: TrainConfig, fidelity: str, randomize: int, collector: bool = False):
    return lambda: make_env(cfg, fidelity, randomize, collector)


def make_vec_env(
    cfg: TrainConfig,
    n_envs: int,
    fidelity: str,
    randomize: int,
    seed: int,
    vec_env: str = "dummy",
    collector: bool = False,
) -> VecEnv:
    """``n_envs`` seeded sub-envs (seeds ``seed, seed+1, ...``) in one VecEnv (``collector``: see make_env)."""
    fns = [_thunk(cfg, fidelity, randomize, collector) for _ in range(n_envs)]
    if vec_env == "ray":
        from knotenv.distributed.ray_vec_env import RayVecEnv

        t = cfg.train
        venv = RayVecEnv(fns, envs_per_actor=t.ray_envs_per_actor or None, address=t.ray_address)
    else:
        venv = SubprocVecEnv(fns) if vec_env == "subproc" else DummyVecEnv(fns)
    venv.seed(seed)
    return venv


def normalize(venv: VecEnv, cfg: TrainConfig, gamma: float, training: bool = True) -> VecEnv:
    """Wrap in VecNormalize when ``normalize.obs`` or ``normalize.reward`` is on (eval: frozen, raw reward)."""
    n = cfg.normalize
    if not (n.obs or n.reward):
        return venv
    keys = ["state"] if cfg.train.obs_mode == "state+pixels" else None  # images stay uint8
    return VecNormalize(
        venv,
        training=training,
        norm_obs=n.obs,
        norm_reward=n.reward and training,
        clip_obs=n.clip_obs,
        gamma=gamma,
        norm_obs_keys=keys,
    )


__all__ = ["make_env", "make_vec_env", "normalize", "pixel_kwargs"]
