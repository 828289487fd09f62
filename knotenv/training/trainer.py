"""One training run: build envs and model, learn with callbacks, save the run folder, evaluate.

``train.py`` is the command line around :func:`run`.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import shutil
import time
from pathlib import Path
from typing import Any

from knotenv.config import ConfigError
from knotenv.configtree import to_dict
from knotenv.machine import versions
from knotenv.training import run_dir as rd
from knotenv.training.baseline_job import BaselineJob
from knotenv.training.callbacks import (
    BEST_DIR,
    AtomicCheckpointCallback,
    ResidualScaleSchedule,
    SuccessEvalCallback,
    ThroughputCallback,
    ValueWarmup,
    save_checkpoint,
)
from knotenv.training.config import TrainConfig, to_resolved_dict
from knotenv.training.envs import make_vec_env, normalize
from knotenv.training.learning_curve import plot_learning_curve

EVAL_SEED_OFFSET = 1_000_000  # the periodic eval env's seeds never collide with training seeds


# SB3 policy per train.obs_mode: images alone (CnnPolicy) or images + state vector (MultiInputPolicy)
POLICIES = {"state": "MlpPolicy", "pixels": "CnnPolicy", "state+pixels": "MultiInputPolicy"}


def _cnn_kwargs(cfg: TrainConfig) -> dict:
    mode, dim = cfg.train.obs_mode, cfg.ppo.cnn_features_dim
    if mode == "pixels":
        return {"features_extractor_kwargs": {"features_dim": dim}}
    if mode == "state+pixels":
        return {"features_extractor_kwargs": {"cnn_output_dim": dim}}
    return {}


def _algo_class(t) -> type:
    """The SB3 class of ``train.algo`` (PPO with ``train.rollout=async``: :class:`AsyncPPO`)."""
    from stable_baselines3 import PPO, SAC

    if t.algo == "ppo" and t.rollout == "async":
        from knotenv.training.async_rollout import AsyncPPO

        return AsyncPPO
    return {"ppo": PPO, "sac": SAC}[t.algo]


def _gamma(cfg: TrainConfig) -> float:
    return cfg.ppo.gamma if cfg.train.algo == "ppo" else cfg.sac.gamma


# fields of the ppo/sac sections that are not SB3 constructor arguments of the same name (they go elsewhere)
NOT_SB3_ARGS = {"net_arch", "activation", "log_std_init", "cnn_features_dim", "value_warmup_rollouts"}


def sb3_kwargs(section, algo_class: type) -> dict[str, Any]:
    """The section's fields that are keyword arguments of ``algo_class`` (same name, same meaning)."""
    accepted = inspect.signature(algo_class.__init__).parameters
    return {
        f.name: getattr(section, f.name)
        for f in dataclasses.fields(section)
        if f.name in accepted and f.name not in NOT_SB3_ARGS
    }


def build_model(cfg: TrainConfig, venv, tb_dir: str | None):
    from knotenv.learning.bc import policy_kwargs

    t = cfg.train
    common = {"tensorboard_log": tb_dir, "seed": t.seed, "device": t.device, "verbose": t.verbose}
    cls = _algo_class(t)
    if t.algo == "ppo":
        p = cfg.ppo
        kw = {**policy_kwargs(p.net_arch, p.activation, p.log_std_init), **_cnn_kwargs(cfg)}
        args = {**sb3_kwargs(p, cls), "target_kl": p.target_kl or None}  # 0 = off
        return cls(POLICIES[t.obs_mode], venv, policy_kwargs=kw, **args, **common)
    s = cfg.sac
    args = {**sb3_kwargs(s, cls), "ent_coef": f"auto_{s.ent_coef_init}" if s.ent_coef_auto else s.ent_coef_init}
    kw = {"net_arch": list(s.net_arch), "log_std_init": s.log_std_init}
    return cls(POLICIES[t.obs_mode], venv, policy_kwargs=kw, **args, **common)


def policy_meta(cfg: TrainConfig, model) -> dict[str, Any]:
    """``policy_meta.json``: what ``policies.loading.load_policy`` needs to rebuild the policy."""
    t = cfg.train
    r = cfg.residual
    scale = r.scale
    if r.scale_start >= 0 and model is not None:  # an annealed scale: the one the policy was last trained with
        scale = ResidualScaleSchedule(r.scale_start, r.scale, r.anneal_steps).scale_at(model.num_timesteps)
    residual = {"base": r.base, "scale": scale} if t.mode == "residual" else None
    return {
        "residual": residual,
        "algo": t.algo,
        "mode": t.mode,
        "env_id": t.env_id,
        "randomize": t.randomize,
        "train_fidelity": t.fidelity,
        "normalize_obs": cfg.normalize.obs,
        "obs_mode": t.obs_mode,
        "pixels": None if t.obs_mode == "state" else to_dict(cfg.pixels),
        "num_timesteps": None if model is None else int(model.num_timesteps),
    }


def _final_settings(cfg: TrainConfig) -> dict[str, Any]:
    """The harness settings of the final evaluation that every policy in it shares (not where it runs)."""
    fe = cfg.final_eval
    return {
        "env_id": cfg.train.env_id,
        "episodes": fe.episodes,
        "seed": fe.seed,
        "randomize": cfg.final_randomize,
        "config": dict(cfg.env) or None,
    }


def start_baseline_job(cfg: TrainConfig, run: Path, rerun: str | None = None) -> BaselineJob | None:
    """With ``final_eval.baseline_during_training``, start playing the baseline's final evaluation now
    (none when there is no final evaluation or baseline, or when ``--rerun`` records the final evaluation)."""
    fe = cfg.final_eval
    if not fe.baseline_during_training or fe.episodes <= 0 or fe.baseline == "none" or rerun:
        return None
    return BaselineJob(run, fe.baseline, {**_final_settings(cfg), "fidelity": fe.fidelity})


def final_evaluation(
    cfg: TrainConfig, run: Path, rerun: str | None = None, baseline_job: BaselineJob | None = None
) -> dict[str, Any] | None:
    """The harness on the trained policy and the baseline (``eval.json``); the transfer gap (``transfer.json``).

    With a ``baseline_job`` (:func:`start_baseline_job`) the baseline's figures come from it, not from
    playing it again here."""
    fe = cfg.final_eval
    if fe.episodes <= 0:
        return None
    from knotenv.eval.harness import evaluate

    model = str(run / "model.zip")
    clone = run / "bc" / "model.zip"
    specs = [model] + ([str(clone)] if clone.is_file() else []) + ([fe.baseline] if fe.baseline != "none" else [])
    common = _final_settings(cfg)
    if fe.workers > 0:
        common.update(ray=cfg.train.ray_address, workers=fe.workers)
    rec = {"rerun": rerun, "rerun_episodes": fe.rerun_episodes or None} if rerun else {}
    pre = {}
    if baseline_job is not None and (fig := baseline_job.figures()) is not None:
        pre[fe.baseline] = fig
    report = evaluate(specs, fidelity=fe.fidelity, json_out=run / "eval.json", precomputed=pre, **rec, **common)
    out = {"eval": report}
    if fe.transfer and cfg.train.fidelity != fe.fidelity:
        at_train = evaluate([model], fidelity=cfg.train.fidelity, json_out=run / "eval_train_fidelity.json", **common)
        s_train = at_train["policies"][model]["success_rate"]
        s_eval = report["policies"][model]["success_rate"]
        gap = {
            "policy": model,
            "episodes": fe.episodes,
            "randomize": cfg.final_randomize,
            f"success_{cfg.train.fidelity}": s_train,
            f"success_{fe.fidelity}": s_eval,
            "gap": s_train - s_eval,
            "train_fidelity": cfg.train.fidelity,
            "eval_fidelity": fe.fidelity,
        }
        rd.write_json(run / "transfer.json", gap)
        print(
            f"transfer gap ({cfg.train.fidelity} → {fe.fidelity}): success {100 * s_train:.0f} % → "
            f"{100 * s_eval:.0f} % (gap {100 * gap['gap']:+.0f} points)"
        )
        out["transfer"] = gap
    return out


def _make_envs(cfg: TrainConfig, seed: int):
    t = cfg.train
    collector = t.rollout == "async" and t.vec_env in ("subproc", "ray")
    venv = make_vec_env(cfg, t.n_envs, t.fidelity, t.randomize, seed, t.vec_env, collector=collector)
    eval_env = None
    if cfg.eval.freq > 0:
        e = cfg.eval
        vec = "subproc" if e.n_envs > 1 else "dummy"
        # collector: the periodic evaluation's sub-envs play their episodes alone (callbacks.evaluate_in_workers)
        eval_env = make_vec_env(
            cfg, e.n_envs, e.fidelity, cfg.eval_randomize, seed + EVAL_SEED_OFFSET, vec, collector=t.obs_mode == "state"
        )
    return venv, eval_env


def _save_final(cfg: TrainConfig, model, run: Path) -> None:
    """model.zip (+ vecnormalize.pkl, policy_meta.json): the last policy, or with ``eval.keep_best`` the best
    periodic evaluation's (``best/best.json`` says which; ``last/`` then keeps the last)."""
    vn = model.get_vec_normalize_env()
    best = rd.read_json(run / BEST_DIR / "best.json") if cfg.eval.keep_best else None
    meta = policy_meta(cfg, model)
    if best is not None:
        last = run / "last"
        rd.save_model(model, last / "model.zip")
        if vn is not None:
            rd.save_vecnormalize(vn, last / "vecnormalize.pkl")
        rd.write_json(last / "policy_meta.json", meta)
        for name in ("model.zip", "vecnormalize.pkl"):
            src = run / BEST_DIR / name
            if src.is_file():
                rd.atomic_write(run / name, lambda tmp, src=src: shutil.copyfile(src, tmp), suffix=src.suffix)
        meta = {**meta, "num_timesteps": best["timesteps"], "kept": "best", "best": best}
        print(
            f"model.zip: the best periodic evaluation's policy ({100 * best['success_rate']:.0f} % at "
            f"{best['timesteps']} steps); the last is in {last}"
        )
    else:
        rd.save_model(model, run / "model.zip")
        if vn is not None:
            rd.save_vecnormalize(vn, run / "vecnormalize.pkl")
    rd.write_json(run / "policy_meta.json", meta)


def train_model(cfg: TrainConfig, run: Path, *, resume: bool = False, command: str = ""):
    """Build (or reload) and learn; save model.zip, vecnormalize.pkl, policy_meta.json and a final checkpoint.

    Returns ``(model, info)``; ``info`` holds the segment's throughput for ``run.json``.
    On Ctrl-C a checkpoint is saved and ``KeyboardInterrupt`` re-raised.
    """
    import torch
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize, VecTransposeImage, is_vecenv_wrapped

    t = cfg.train
    torch.set_num_threads(t.torch_threads)
    run = Path(run)
    ckpt = rd.latest_checkpoint(run) if resume else None
    if resume and ckpt is None:
        raise ConfigError(f"--resume {run}: no checkpoint in {run / rd.CHECKPOINTS}; nothing to resume")
    if not resume:
        run.mkdir(parents=True, exist_ok=True)
        # next to the checkpoints too, so load_policy rebuilds a checkpoint exactly like model.zip
        rd.write_json(run / rd.CHECKPOINTS / "policy_meta.json", policy_meta(cfg, None))
        rd.write_yaml(
            run / "config.yaml",
            to_resolved_dict(cfg),
            header=f"# resolved training config (every field)\n# command: {command}\n",
        )
    start_steps = ckpt[0] if ckpt else 0
    seed = t.seed + start_steps  # a resumed run does not replay the first segment's random stream
    set_random_seed(seed)
    venv, eval_env = _make_envs(cfg, seed)
    gamma = _gamma(cfg)
    tb = str(run / "tb")
    if ckpt:
        steps, zip_path, vn_path = ckpt
        if vn_path is not None:
            venv = VecNormalize.load(str(vn_path), venv)
            venv.training = cfg.bc.demos == 0  # a clone's fine-tune keeps its demos' statistics
        elif cfg.normalize.obs or cfg.normalize.reward:
            raise ConfigError(f"--resume {run}: checkpoint {zip_path.name} has no VecNormalize stats next to it")
        model = _algo_class(t).load(str(zip_path), env=venv, device=t.device, tensorboard_log=tb)
        model.set_random_seed(seed)
        print(f"resuming {run} from {zip_path.name} at {model.num_timesteps} steps")
    elif cfg.bc.demos > 0:  # clone DART demos, then fine-tune the clone on observations normalized as it saw them
        from knotenv.training.clone_start import clone_into_run, frozen_normalize, start_from_clone

        clone, clone_vn = clone_into_run(cfg, run, venv.observation_space, venv.action_space, verbose=t.verbose)
        venv = frozen_normalize(venv, clone_vn)
        model = build_model(cfg, venv, tb)
        start_from_clone(model, clone)
    else:
        venv = normalize(venv, cfg, gamma, training=True)
        model = build_model(cfg, venv, tb)
    if eval_env is not None:
        eval_env = normalize(eval_env, cfg, gamma, training=False)
        if is_vecenv_wrapped(model.get_env(), VecTransposeImage):  # SB3 wrapped the image env: match it
            eval_env = VecTransposeImage(eval_env)

    callbacks = [AtomicCheckpointCallback(run, cfg.checkpoint.freq, t.n_envs, verbose=t.verbose)]
    if eval_env is not None:
        callbacks.append(
            SuccessEvalCallback(
                eval_env,
                run,
                cfg.eval.freq,
                t.n_envs,
                cfg.eval.episodes,
                deterministic=cfg.eval.deterministic,
                at_start=cfg.eval.at_start,
                verbose=t.verbose,
                keep_best=cfg.eval.keep_best,
            )
        )
    r = cfg.residual
    if t.mode == "residual" and r.scale_start >= 0:
        callbacks.append(ResidualScaleSchedule(r.scale_start, r.scale, r.anneal_steps, verbose=t.verbose))
    if t.algo == "ppo" and cfg.ppo.value_warmup_rollouts > 0:
        callbacks.append(ValueWarmup(cfg.ppo.value_warmup_rollouts, verbose=t.verbose))
    meter = ThroughputCallback()
    callbacks.append(meter)
    remaining = t.total_timesteps - model.num_timesteps
    interrupted = False
    try:
        if remaining > 0:
            try:
                model.learn(
                    remaining,
                    callback=callbacks,
                    progress_bar=t.progress_bar,
                    tb_log_name="run",
                    reset_num_timesteps=not ckpt,
                )
            except KeyboardInterrupt:
                interrupted = True
        else:
            print(f"{run} is already at {model.num_timesteps} >= train.total_timesteps={t.total_timesteps} steps")
        save_checkpoint(model, run)
        if interrupted:
            print(f"\ninterrupted at {model.num_timesteps} steps; continue with: python train.py --resume {run}")
            raise KeyboardInterrupt
        _save_final(cfg, model, run)
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()
    segment = {
        "started_at_steps": start_steps,
        "num_timesteps": int(model.num_timesteps),
        "wall_s": meter.wall_s,
        "steps_per_s": meter.steps_per_s,
        "cpu_s": meter.cpu_s,
        "steps_per_cpu_s": meter.steps_per_cpu_s,
        "cpu_s_learner": meter.cpu_s_learner,  # this process: inference, rollout buffer, PPO updates
        "cpu_s_envs": meter.cpu_s_envs,  # the SubprocVecEnv workers (None for other vec envs)
        "steps_per_s_after_first_rollout": meter.steps_per_s_after_first,
        "vec_env": t.vec_env,
        "n_envs": t.n_envs,
    }
    return model, segment


def run(
    cfg: TrainConfig, run: Path, *, resume: bool = False, rerun: str | None = None, command: str = ""
) -> dict[str, Any]:
    """Train (or continue) into ``run``, plot, evaluate. Returns the summary also written to ``run.json``."""
    run = Path(run)
    prev = run / "run.json"
    info: dict[str, Any] = json.loads(prev.read_text()) if resume and prev.is_file() else {}
    info.update({"command": command, "versions": versions()})
    info.setdefault("segments", [])
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    if not resume:
        run.mkdir(parents=True, exist_ok=True)
    job = start_baseline_job(cfg, run, rerun) if run.is_dir() else None  # (train_model refuses a missing --resume)
    try:
        model, segment = train_model(cfg, run, resume=resume, command=command)
    except BaseException:
        if job is not None:
            job.stop()
        raise
    info["segments"].append({"started": started, "command": command, **segment})
    info["num_timesteps"] = int(model.num_timesteps)
    t = cfg.train
    plot_learning_curve(
        run / "eval" / "evaluations.npz",
        run / "learning_curve.png",
        f"{t.algo.upper()} {t.mode} {t.env_id} randomize={t.randomize} ({run.name})",
    )
    t0 = time.perf_counter()
    result = final_evaluation(cfg, run, rerun=rerun, baseline_job=job)
    info["final_eval_wall_s"] = time.perf_counter() - t0
    if result is not None:
        info["success_rate"] = {k: v["success_rate"] for k, v in result["eval"]["policies"].items()}
        if "transfer" in result:
            info["transfer"] = result["transfer"]
    info["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    rd.write_json(run / "run.json", info)
    return info


__all__ = [
    "build_model",
    "final_evaluation",
    "plot_learning_curve",
    "policy_meta",
    "run",
    "start_baseline_job",
    "train_model",
]
