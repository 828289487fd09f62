"""PPO with a reverse curriculum from demonstration states (Salimans & Chen 2018; RFCL, ICLR 2024).

No behaviour cloning and no script in the policy: the scripted knot only *records* the demonstrations whose
states the episodes start from. The pipeline, :func:`train_reverse_curriculum`:

1. record a demo bank (:func:`knotenv.learning.demo_bank.record_demo_bank`): ``demos.count`` scripted demos from
   seeds ``demos.seed``...; in delta action mode the script drives the env through
   :class:`~knotenv.envs.actions.DeltaFromAbsolute`, so the stored actions and targets are the env's own;
2. train PPO on ``run.n_envs`` sub-envs, each a :class:`~knotenv.envs.curriculum.ReverseCurriculum` over the
   bank. The sub-envs share one schedule (:func:`share_schedule`): a start moves back after ``curriculum.window``
   episodes from it, whichever sub-env played them;
3. log the curriculum (``curriculum.json`` + ``curriculum.png`` in the run folder: how far back the starts are,
   the success rate from the current starts) and checkpoint; ``resume=True`` continues from the newest checkpoint
   with the schedule it had;
4. evaluate with the harness from the standard reset on held-out seeds (``final_eval``; never a demo state).

Command: ``python -m knotenv.learning.reverse_curriculum --config configs/ppo_reverse_curriculum.yaml``. Outputs in
the run folder: ``model.zip``, ``vecnormalize.pkl``, ``policy_meta.json`` (what the harness loads), ``env.yaml``
(the env overrides the policy was trained with: pass it to ``python -m knotenv.cli.evaluate --config``),
``curriculum.json``/``.png`` and ``eval.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
import time
from pathlib import Path

import gymnasium as gym
import yaml

from knotenv.atomic import atomic_write, write_json_atomic
from knotenv.configtree import ConfigError
from knotenv.envs.curriculum import ReverseCurriculum
from knotenv.knots import catalog
from knotenv.learning.curriculum_log import (
    log_callback,
    restore_schedule,
)
from knotenv.learning.rc_config import RCConfig, resolve, to_plain
from knotenv.machine import machine_info

CKPT_DIR = "checkpoints"


# ------------------------------------------------------------------------------------------------ envs
def record_bank(cfg: RCConfig, path: str | Path) -> dict:
    """Record ``demos.count`` scripted demos into ``path`` with the training env's config; returns the meta."""
    from knotenv.envs.actions import DeltaFromAbsolute
    from knotenv.envs.knot import knot_task
    from knotenv.learning.demo_bank import record_demo_bank
    from knotenv.policies.loading import scripted_policy

    knot, d = cfg.run.knot, cfg.demos
    policy = None
    if cfg.env.get("action.mode") == "delta":  # the script gives absolute targets: drive them as target steps

        def policy(env):
            return DeltaFromAbsolute(scripted_policy(knot, env), knot_task(env))

    return record_demo_bank(
        path,
        knot=knot,
        seeds=range(d.seed, d.seed + d.count),
        randomize=cfg.run.randomize,
        fidelity=cfg.run.fidelity,
        config=dict(cfg.env),
        policy=policy,
    )


def share_schedule(wrappers: list[ReverseCurriculum]) -> None:
    """Make every wrapper use the first one's starts, results and episode counts (sub-envs in one process)."""
    first = wrappers[0]
    for w in wrappers[1:]:
        if w.lengths != first.lengths:
            raise ValueError("curricula share a schedule only over the same demonstrations")
        w.start, w.results, w.episodes = first.start, first.results, first.episodes


def make_curriculum_envs(cfg: RCConfig, bank_path: str | Path, seed: int):
    """A DummyVecEnv of ``run.n_envs`` Monitor(ReverseCurriculum(knot env)) sub-envs sharing one schedule.

    Returns ``(venv, wrappers)``; ``wrappers[0]`` holds the shared schedule."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from knotenv.envs.demo_start import load_bank

    bank = load_bank(bank_path)
    env_id = catalog.get(cfg.run.knot).env_id
    wrappers: list[ReverseCurriculum] = []

    def make(i: int):
        def thunk():
            env = gym.make(env_id, randomize=cfg.run.randomize, fidelity=cfg.run.fidelity, config=dict(cfg.env))
            env.unwrapped.set_demo_bank(bank)
            w = ReverseCurriculum(env, cfg.curriculum, seed=seed + i)
            wrappers.append(w)
            return Monitor(w)

        return thunk

    venv = DummyVecEnv([make(i) for i in range(cfg.run.n_envs)])
    share_schedule(wrappers)
    venv.seed(seed)
    return venv, wrappers


# ------------------------------------------------------------------------------------------------ training
def _build_ppo(cfg: RCConfig, venv):
    import torch
    from stable_baselines3 import PPO

    p = cfg.ppo
    args = {f.name: getattr(p, f.name) for f in dataclasses.fields(p) if f.name not in ("log_std_init", "net_arch")}
    arch = [int(n) for n in p.net_arch]  # separate actor and critic MLPs, SB3's tanh
    kw = {"net_arch": {"pi": arch, "vf": list(arch)}, "activation_fn": torch.nn.Tanh, "log_std_init": p.log_std_init}
    return PPO("MlpPolicy", venv, policy_kwargs=kw, seed=cfg.run.seed, device="cpu", verbose=0, **args)


def _latest(run: Path):
    ckpts = sorted(run.glob(f"{CKPT_DIR}/model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1]))
    return ckpts[-1] if ckpts else None


def _save(model, zip_path: Path) -> None:
    vn = model.get_vec_normalize_env()
    atomic_write(zip_path.with_name(zip_path.stem + "_vecnormalize.pkl"), vn.save)
    atomic_write(zip_path, model.save, suffix=".zip")


def train_reverse_curriculum(
    config=None, run_dir: str | Path = "runs/ppo_reverse_curriculum", resume=False, command: str = ""
) -> Path:
    """Record demos (or use ``demos.path``), train PPO from their states with the reverse curriculum, save and
    evaluate from the standard reset. ``config``: an :class:`RCConfig`, a YAML path or a dict of overrides.
    Returns the path of ``model.zip`` (with ``vecnormalize.pkl`` and ``policy_meta.json`` beside it); ``run.json``
    lists each training segment (command, steps, wall time)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    run = Path(run_dir)
    if resume:
        cfg = resolve(run / "config.yaml")
    else:
        cfg = config if isinstance(config, RCConfig) else resolve(config)
        if (run / "config.yaml").exists():
            raise ConfigError(f"{run} already holds a run; pick a new folder or resume it")
        run.mkdir(parents=True, exist_ok=True)
        atomic_write(run / "config.yaml", lambda tmp: Path(tmp).write_text(yaml.safe_dump(to_plain(cfg))))
        atomic_write(run / "env.yaml", lambda tmp: Path(tmp).write_text(yaml.safe_dump(dict(cfg.env))))
    torch.set_num_threads(cfg.run.torch_threads)
    bank = Path(cfg.demos.path) if cfg.demos.path else run / "demos.npz"
    if not bank.is_file():
        t0 = time.perf_counter()
        meta = record_bank(cfg, bank)
        kept, wall = len(meta["seeds"]), time.perf_counter() - t0
        print(f"demo bank {bank}: {kept}/{meta['tried']} demos verified ({wall:.0f} s)")
    ckpt = _latest(run) if resume else None
    if resume and ckpt is None:
        raise ConfigError(f"resume {run}: no checkpoint in {run / CKPT_DIR}")
    done_steps = int(ckpt.stem.split("_")[1]) if ckpt else 0
    seed = cfg.run.seed + done_steps
    set_random_seed(seed)
    venv, wrappers = make_curriculum_envs(cfg, bank, seed)
    w = wrappers[0]
    rows: list[dict] = []
    if ckpt:
        venv = VecNormalize.load(str(ckpt.with_name(ckpt.stem + "_vecnormalize.pkl")), venv)
        model = PPO.load(str(ckpt), env=venv, device="cpu")
        saved = json.loads((run / "curriculum.json").read_text())
        rows = [r for r in saved["rows"] if r["timesteps"] <= done_steps]
        restore_schedule(w, saved["schedule"])
        print(f"resuming {run} at {model.num_timesteps} steps, curriculum progress {w.progress:.2f}")
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=cfg.ppo.gamma)
        model = _build_ppo(cfg, venv)
    title = f"PPO + reverse curriculum, {cfg.run.knot} L{cfg.run.randomize} {cfg.run.fidelity} ({run.name})"
    log = log_callback(w, run, cfg.run.log_freq, cfg.run.n_envs, rows, title)
    every = max(cfg.run.checkpoint_freq // cfg.run.n_envs, 1) if cfg.run.checkpoint_freq else 0

    class Checkpoint(BaseCallback):
        def _on_step(self) -> bool:
            if every and self.n_calls % every == 0:
                log.flush()  # the schedule saved with the checkpoint is the one it trained with
                _save(self.model, run / CKPT_DIR / f"model_{self.num_timesteps}_steps.zip")
            return True

    t_start, steps_start = time.perf_counter(), model.num_timesteps
    try:
        model.learn(
            cfg.run.total_timesteps - model.num_timesteps, callback=[log, Checkpoint()], reset_num_timesteps=not ckpt
        )
    except KeyboardInterrupt:
        print(f"interrupted at {model.num_timesteps} steps")
    log.flush()
    _save(model, run / CKPT_DIR / f"model_{model.num_timesteps}_steps.zip")
    venv.close()
    model_path = save_policy(cfg, model, run)
    info = json.loads((run / "run.json").read_text()) if (run / "run.json").is_file() else {"segments": []}
    seg = {"command": command, "started_at_steps": steps_start, "num_timesteps": int(model.num_timesteps)}
    info["segments"].append({**seg, "wall_s": time.perf_counter() - t_start, "progress": w.progress})
    write_json_atomic(run / "run.json", info)
    if cfg.final_eval.episodes > 0:
        final_evaluation(cfg, model_path, run / "eval.json")
    return model_path


def save_policy(cfg: RCConfig, model, run: Path) -> Path:
    """model.zip + vecnormalize.pkl + policy_meta.json: what ``knotenv.policies.loading.load_policy`` reads."""
    zip_path = run / "model.zip"
    atomic_write(run / "vecnormalize.pkl", model.get_vec_normalize_env().save)
    atomic_write(zip_path, model.save, suffix=".zip")
    meta = {
        "residual": None,
        "algo": "ppo",
        "mode": "full",
        "env_id": catalog.get(cfg.run.knot).env_id,
        "randomize": cfg.run.randomize,
        "train_fidelity": cfg.run.fidelity,
        "normalize_obs": True,
        "obs_mode": "state",
        "pixels": None,
        "num_timesteps": int(model.num_timesteps),
        "env": dict(cfg.env),
        "start": "reverse curriculum over demo states",
    }
    write_json_atomic(run / "policy_meta.json", meta)
    return zip_path


def final_evaluation(cfg: RCConfig, model_path: Path, json_out: Path) -> dict:
    """The harness from the standard reset, on seeds ``final_eval.seed``... (never a demonstration state)."""
    from knotenv.eval.harness import evaluate

    fe = cfg.final_eval
    return evaluate(
        [str(model_path)],
        catalog.get(cfg.run.knot).env_id,
        episodes=fe.episodes,
        seed=fe.seed,
        randomize=cfg.run.randomize,
        fidelity=fe.fidelity,
        config=dict(cfg.env) or None,
        json_out=json_out,
        progress=False,
    )


def results_record(run: Path, eval_json: Path | None = None) -> dict:
    """A docs/results record of a run: config, curriculum curve, harness figures, machine and commit."""
    run = Path(run)
    eval_json = Path(eval_json or run / "eval.json")
    ev = json.loads(eval_json.read_text()) if eval_json.is_file() else None
    cur = json.loads((run / "curriculum.json").read_text())
    info = json.loads((run / "run.json").read_text()) if (run / "run.json").is_file() else {}
    figures = ("success_rate", "ci95", "episodes", "successes", "failure_reasons")
    return {
        "kind": "ppo_reverse_curriculum",
        "policy": None if ev is None else {f: v.get(f) for v in ev["policies"].values() for f in figures},
        "curriculum_reached": cur["rows"][-1] if cur["rows"] else None,
        "eval_command": None if ev is None else ev.get("command"),
        "segments": info.get("segments"),
        "config": yaml.safe_load((run / "config.yaml").read_text()),
        "curriculum": cur,
        "eval": ev,
        "machine": machine_info(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m knotenv.learning.reverse_curriculum", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--config", help="YAML config (sections run, demos, curriculum, ppo, final_eval, env)")
    ap.add_argument("--run-dir", default="runs/ppo_reverse_curriculum")
    ap.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its newest checkpoint")
    ap.add_argument("overrides", nargs="*", help="key=value overrides, e.g. run.total_timesteps=2000")
    a = ap.parse_args(argv)
    import signal

    from knotenv.configtree import parse_kv

    def stop(signum, frame):  # SIGTERM ends training like Ctrl-C: checkpoint, save, evaluate
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)

    cfg = None if a.resume else resolve(a.config, parse_kv(a.overrides))
    command = shlex.join(
        ["python", "-m", "knotenv.learning.reverse_curriculum", *(argv if argv is not None else sys.argv[1:])]
    )
    path = train_reverse_curriculum(cfg, a.run_dir, resume=a.resume, command=command)
    print(f"done: {path}")
    return 0


__all__ = [
    "RCConfig",
    "final_evaluation",
    "make_curriculum_envs",
    "record_bank",
    "resolve",
    "results_record",
    "save_policy",
    "share_schedule",
    "train_reverse_curriculum",
]

if __name__ == "__main__":
    raise SystemExit(main())
