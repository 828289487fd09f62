"""The main job's first stage: collect DART demos, clone them, and hand the clone to PPO as its start.

With ``bc.demos > 0``, :func:`clone_into_run` plays the scripted knot with DART noise
(:func:`knotenv.learning.dart.collect`, ``bc.workers`` processes, at ``train.fidelity`` and
``train.randomize``), fits the actor of a PPO ``MlpPolicy`` of the run's architecture to the clean labels
(:func:`knotenv.learning.bc.clone`) and saves it as ``bc/model.zip`` (with ``vecnormalize.pkl`` and
``policy_meta.json``: the harness evaluates it like any SB3 model) and ``bc/bc.json`` (the demos and the fit).
:func:`start_from_clone` copies those weights into the freshly built PPO model, whose observations are
normalized by the demos' statistics, frozen (:func:`frozen_normalize`), so the fine-tune sees exactly
what the clone was fitted on.
"""

from __future__ import annotations

from pathlib import Path

from knotenv.learning import bc, dart
from knotenv.training import run_dir as rd
from knotenv.training.config import TrainConfig

BC_DIR = "bc"


def bc_config(cfg: TrainConfig) -> bc.BCConfig:
    p, b = cfg.ppo, cfg.bc
    return bc.BCConfig(
        epochs=b.epochs,
        learning_rate=b.learning_rate,
        batch_size=b.batch_size,
        net_arch=tuple(p.net_arch),
        activation=p.activation,
        log_std_init=p.log_std_init,
        clip_obs=cfg.normalize.clip_obs,
        seed=cfg.train.seed,
    )


def clone_into_run(cfg: TrainConfig, run: Path, observation_space, action_space, verbose: int = 1):
    """Collect, clone and save into ``run/bc``. Returns ``(model, vecnormalize)``."""
    t, b = cfg.train, cfg.bc
    if verbose:
        print(f"collecting {b.demos} DART demos (sigma {b.sigma}) on {b.workers} processes ...")
    demos = dart.collect(
        b.demos,
        b.sigma,
        env_id=t.env_id,
        expert=cfg.residual.base,
        seed=b.seed,
        randomize=t.randomize,
        fidelity=t.fidelity,
        config=dict(cfg.env) or None,
        workers=b.workers,
    )
    summary = demos.summary()
    if verbose:
        print(
            f"demos: {summary['steps']} steps, the noisy script tied {summary['script_successes']}/{demos.episodes} "
            f"({summary['wall_s']:.0f} s); cloning ..."
        )
    model, vn, info = bc.clone(demos, observation_space, action_space, bc_config(cfg), verbose=verbose)
    if verbose:
        print(f"cloned: mse {info['final_mse']:.5f} after {info['epochs']} epochs ({info['wall_s']:.0f} s)")
    meta = {"env_id": t.env_id, "randomize": t.randomize, "train_fidelity": t.fidelity, "demos": summary}
    bc.save(model, vn, run / BC_DIR, meta)
    rd.write_json(run / BC_DIR / "bc.json", {"demos": summary, "fit": info})
    return model, vn


def frozen_normalize(venv, vn):
    """``venv`` in a ``VecNormalize`` with ``vn``'s observation statistics, frozen, and raw rewards."""
    from stable_baselines3.common.vec_env import VecNormalize

    out = VecNormalize(venv, training=False, norm_obs=True, norm_reward=False, clip_obs=vn.clip_obs)
    out.obs_rms = vn.obs_rms.copy()
    return out


def start_from_clone(model, clone) -> None:
    """Copy the clone's actor (MLP, action head, log std) into ``model``'s policy; the critic stays fresh."""
    src = clone.policy.state_dict()
    keep = {k: v for k, v in src.items() if not k.startswith(("mlp_extractor.value_net", "value_net"))}
    missing = [k for k in keep if k not in model.policy.state_dict()]
    if missing:
        raise ValueError(f"the clone's weights {missing} have no place in the PPO policy (architectures differ)")
    model.policy.load_state_dict(keep, strict=False)


__all__ = ["BC_DIR", "bc_config", "clone_into_run", "frozen_normalize", "start_from_clone"]
