"""Training throughput of the README's main job for :mod:`knotenv.bench` (issue #12).

Trains the async residual PPO job (``configs/ppo_residual_async.yaml``: residual PPO, fast fidelity, level 1,
SubprocVecEnv) for a few PPO rollouts with 1 and with 2 sub-envs (and with 2 in the other ``train.rollout``
mode), in a throw-away run folder, with no
evaluations and no checkpoints on the way, and reports what ``train.py`` writes into ``run.json``:
env steps per wall second and per CPU second of ``model.learn``, rollouts and updates together. So the
figure is the main job's, not a bare env loop's (that is the ``parallel`` block).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from knotenv.config import ConfigError

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "ppo_residual_async.yaml"


def main_job_config(
    n_envs: int, rollouts: int, n_steps: int | None = None, config: Path = DEFAULT_CONFIG, rollout: str | None = None
):
    """The main job's TrainConfig cut to ``rollouts`` PPO rollouts of ``n_envs`` sub-envs, nothing on the way
    (``rollout``: ``train.rollout`` instead of the main job's)."""
    from knotenv.training.config import resolve

    if not Path(config).is_file():
        raise ConfigError(f"the main job's config {config} is missing (the bench runs from a source checkout)")
    if rollouts < 1 or n_envs < 1:
        raise ValueError(f"rollouts={rollouts} and n_envs={n_envs} must be >= 1")
    over: dict = {"train.n_envs": n_envs, "train.progress_bar": False, "train.verbose": 0, "eval.freq": 0}
    if n_steps is not None:
        over["ppo.n_steps"] = n_steps
    if rollout is not None:
        over["train.rollout"] = rollout
    cfg = resolve(config, over)
    total = cfg.ppo.n_steps * n_envs * rollouts
    return resolve(config, over, {"train.total_timesteps": total, "checkpoint.freq": total})


def training_throughput(
    n_envs: tuple[int, ...] = (1, 2), rollouts: int = 1, n_steps: int | None = None, log=print
) -> dict:
    """Env steps per second of the main job's training with each sub-env count, and the ratio of 2 to 1;
    with 2 sub-envs also in the other ``train.rollout`` mode (lockstep or async), and the ratio of async to
    lockstep after the first rollout."""
    from knotenv.training.trainer import train_model

    out: dict = {"config": str(DEFAULT_CONFIG), "rollouts": rollouts, "layouts": {}}
    runs = [(f"{n}_envs", n, None) for n in n_envs]
    other = {"lockstep": "async", "async": "lockstep"}[main_job_config(2, rollouts, n_steps).train.rollout]
    if 2 in n_envs:
        runs.append((f"2_envs_{other}", 2, other))
    for key, n, rollout in runs:
        cfg = main_job_config(n, rollouts, n_steps, rollout=rollout)
        t = cfg.train
        log(f"main-job training, {n} env(s), {t.total_timesteps} steps ({t.vec_env}, {t.rollout} rollouts)")
        with tempfile.TemporaryDirectory(prefix="knotenv-bench-train-") as d:
            _, seg = train_model(cfg, Path(d) / "run")
        done = seg["num_timesteps"]
        out["layouts"][key] = {
            "n_envs": n,
            "vec_env": cfg.train.vec_env,
            "rollout": cfg.train.rollout,
            "n_steps": cfg.ppo.n_steps,
            "env_steps": seg["num_timesteps"],
            "wall_s": seg["wall_s"],
            "env_steps_per_s": seg["steps_per_s"],
            "env_steps_per_cpu_s": seg["steps_per_cpu_s"],
            # CPU ms per env step: the learner process, and the sub-env workers (physics, the residual's base)
            "learner_cpu_ms_per_step": 1e3 * seg["cpu_s_learner"] / done,
            "env_cpu_ms_per_step": None if seg["cpu_s_envs"] is None else 1e3 * seg["cpu_s_envs"] / done,
            "env_steps_per_s_after_first_rollout": seg["steps_per_s_after_first_rollout"],
        }
    lay = out["layouts"]
    if "1_envs" in lay and "2_envs" in lay:
        out["ratio_2env_vs_1env"] = lay["2_envs"]["env_steps_per_s"] / lay["1_envs"]["env_steps_per_s"]
    if "2_envs" in lay:
        # after the first rollout: a new run's first rollout steps in lockstep in both (async_rollout.py)
        key = "env_steps_per_s_after_first_rollout"
        by = {b["rollout"]: b[key] for b in (lay["2_envs"], lay[f"2_envs_{other}"])}
        out["ratio_async_vs_lockstep"] = by["async"] / by["lockstep"]
    return out


__all__ = ["DEFAULT_CONFIG", "main_job_config", "training_throughput"]
