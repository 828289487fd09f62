"""Training throughput of the README's main job for :mod:`knotenv.bench` (issue #12).

Trains the main job's own config (``configs/default.yaml``: residual PPO, fast fidelity, level 1,
SubprocVecEnv) for a few PPO rollouts with 1 and with 2 sub-envs, in a throw-away run folder, with no
evaluations and no checkpoints on the way, and reports what ``train.py`` writes into ``run.json``:
env steps per wall second and per CPU second of ``model.learn``, rollouts and updates together. So the
figure is the main job's, not a bare env loop's (that is the ``parallel`` block).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from knotenv.config import ConfigError

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "default.yaml"


def main_job_config(n_envs: int, rollouts: int, n_steps: int | None = None, config: Path = DEFAULT_CONFIG):
    """The main job's TrainConfig cut to ``rollouts`` PPO rollouts of ``n_envs`` sub-envs, nothing on the way."""
    from knotenv.training.config import resolve

    if not Path(config).is_file():
        raise ConfigError(f"the main job's config {config} is missing (the bench runs from a source checkout)")
    if rollouts < 1 or n_envs < 1:
        raise ValueError(f"rollouts={rollouts} and n_envs={n_envs} must be >= 1")
    over: dict = {"train.n_envs": n_envs, "train.progress_bar": False, "train.verbose": 0, "eval.freq": 0}
    if n_steps is not None:
        over["ppo.n_steps"] = n_steps
    cfg = resolve(config, over)
    total = cfg.ppo.n_steps * n_envs * rollouts
    return resolve(config, over, {"train.total_timesteps": total, "checkpoint.freq": total})


def training_throughput(
    n_envs: tuple[int, ...] = (1, 2), rollouts: int = 1, n_steps: int | None = None, log=print
) -> dict:
    """Env steps per second of the main job's training with each sub-env count, and the ratio of 2 to 1."""
    from knotenv.training.trainer import train_model

    out: dict = {"config": str(DEFAULT_CONFIG), "rollouts": rollouts, "layouts": {}}
    for n in n_envs:
        cfg = main_job_config(n, rollouts, n_steps)
        log(f"main-job training, {n} env(s), {cfg.train.total_timesteps} steps ({cfg.train.vec_env})")
        with tempfile.TemporaryDirectory(prefix="knotenv-bench-train-") as d:
            _, seg = train_model(cfg, Path(d) / "run")
        out["layouts"][f"{n}_envs"] = {
            "n_envs": n,
            "vec_env": cfg.train.vec_env,
            "n_steps": cfg.ppo.n_steps,
            "env_steps": seg["num_timesteps"],
            "wall_s": seg["wall_s"],
            "env_steps_per_s": seg["steps_per_s"],
            "env_steps_per_cpu_s": seg["steps_per_cpu_s"],
        }
    lay = out["layouts"]
    if "1_envs" in lay and "2_envs" in lay:
        out["ratio_2env_vs_1env"] = lay["2_envs"]["env_steps_per_s"] / lay["1_envs"]["env_steps_per_s"]
    return out


__all__ = ["DEFAULT_CONFIG", "main_job_config", "training_throughput"]
