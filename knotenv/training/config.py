"""Typed training config: the dataclasses below are the source of truth.

A training YAML (``configs/*.yaml``) and ``key=value`` overrides only override
these defaults. Sections: ``train`` (algorithm, env, vectorization, budget),
``residual`` (base policy and correction scale), ``normalize`` (VecNormalize),
``ppo``/``sac`` (algorithm hyper-parameters), ``bc`` (behaviour cloning from DART demos before PPO),
``eval`` (the periodic
EvalCallback), ``checkpoint``, ``final_eval`` (the harness run at the end) and
``env`` (overrides of :class:`knotenv.config.KnotEnvConfig`, applied on top of
each fidelity). :func:`resolve` refuses an unknown key or a bad value with a
:class:`~knotenv.config.ConfigError` naming the field and its allowed range, so
a broken config never starts a training run.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from knotenv import ladder_env_ids
from knotenv.config import FIDELITIES, make_config
from knotenv.configtree import ConfigError, F, apply_overrides, check_tree, config_tree, flatten, load_yaml, plain
from knotenv.envs.cameras import PixelsConfig, validate_pixels
from knotenv.knots import catalog
from knotenv.policies.loading import builtin_names, scripted_names
from knotenv.training.algo_config import BCSection, PPOSection, SACSection


def _one_of(names, what: str):
    """A field check against a list that is read when checked (the catalog may grow after import)."""

    def check(path: str, value):
        allowed = names()
        if value not in allowed:
            raise ConfigError(f"{path}={value!r} is not allowed; choose one of {allowed} ({what})")
        return value

    return check


_knot_env_id = _one_of(
    lambda: [i for s in catalog.specs() for i in ladder_env_ids(s).values()],
    "the knot envs of the catalog and their task ladders' rungs",
)
_base_policy = _one_of(scripted_names, "the scripted knots of the catalog")
_baseline = _one_of(lambda: [*builtin_names(), "none"], "a built-in policy, or none")
BIG = 10**12
OBS_MODES = ("state", "pixels", "state+pixels")


@dataclass
class RunSection:
    """What to train, on which env, for how long."""

    algo: str = F(
        "ppo", choices=("ppo", "sac"), doc="SB3 algorithm: PPO (on-policy) or SAC (off-policy, with a replay buffer)"
    )
    mode: str = F(
        "residual", doc="residual: correct a scripted base; full: control everything", choices=("residual", "full")
    )
    env_id: str = F(
        "knotenv/SymmetricKnot-v0",
        check=_knot_env_id,
        doc="the knot env to train on: one of the catalog's knot env ids",
    )
    obs_mode: str = F("state", doc="state vector, images (section pixels) or both", choices=OBS_MODES)
    randomize: int = F(0, 0, 2, "randomization level of the training env (knotenv.envs.randomize; 0: nominal)")
    fidelity: str = F(
        "fast", doc="simulation fidelity of the training env: fast, the one made to train on", choices=FIDELITIES
    )
    total_timesteps: int = F(20_000, 1, BIG, "env steps over all sub-envs")
    n_envs: int = F(2, 1, 64, "parallel sub-envs")
    vec_env: str = F(
        "dummy",
        doc="dummy: in-process; subproc: one process per sub-env; ray: sub-envs in Ray actors (docs/how-to/ray.md)",
        choices=("dummy", "subproc", "ray"),
    )
    rollout: str = F(
        "lockstep",
        doc="PPO with vec_env=subproc or ray only: lockstep = SB3's (every sub-env steps once per vector step, the "
        "slowest sets the pace); async = each sub-env steps at its own pace into its own buffer column "
        "(knotenv/training/async_rollout.py: no core idles while another sub-env runs its pull test)",
        choices=("lockstep", "async"),
    )
    ray_address: str = F(
        "local", doc="vec_env=ray or final_eval.workers > 0 only: local | auto | HOST:PORT of the head node"
    )
    ray_envs_per_actor: int = F(0, 0, 64, "vec_env=ray only: sub-envs per Ray actor; 0 = spread over the cluster CPUs")
    seed: int = F(0, 0, 2**31 - 1, "seeds torch, numpy, the envs and the action spaces")
    torch_threads: int = F(
        1, 1, 64, "torch.set_num_threads: 1 is usually fastest for these small networks on shared cores"
    )
    device: str = F(
        "cpu",
        choices=("cpu", "cuda", "auto"),
        doc="torch device of the policy: cpu, since the networks are small and the env sets the pace",
    )
    progress_bar: bool = F(True, doc="tqdm/rich progress bar during learning")
    verbose: int = F(1, 0, 2, "SB3 verbosity")


@dataclass
class ResidualSection:
    """``mode: residual`` only: env action = clip(base + scale * a, -1, 1)."""

    base: str = F(
        "scripted-symmetric",
        check=_base_policy,
        doc="the scripted policy that the residual corrects: a scripted knot of the catalog",
    )
    scale: float = F(
        0.2,
        0.0,
        1.0,
        "largest correction, in normalized action units: small, so exploration does not break the base knot",
    )
    scale_start: float = F(
        -1.0,
        -1.0,
        1.0,
        "the scale at step 0, moved linearly to residual.scale over residual.anneal_steps; -1 = residual.scale "
        "throughout. A residual that explores at full scale from the start breaks the base's knot, so start near 0",
    )
    anneal_steps: int = F(0, 0, BIG, "env steps over which the scale moves from scale_start to scale")


@dataclass
class NormalizeSection:
    """SB3 VecNormalize; statistics are saved next to the model and every checkpoint."""

    obs: bool = F(True, doc="normalize observations (running mean/std)")
    reward: bool = F(False, doc="normalize rewards by a running return std")
    clip_obs: float = F(10.0, 0.1, 1e6, "clip normalized observations to ±clip_obs")


@dataclass
class EvalSection:
    """The periodic EvalCallback: ``eval/success_rate`` in TensorBoard and ``eval/evaluations.npz``."""

    freq: int = F(10_000, 0, BIG, "env steps (over all sub-envs) between evaluations; 0 = off")
    episodes: int = F(4, 1, 10**4, doc="episodes per periodic evaluation")
    n_envs: int = F(
        1,
        1,
        64,
        "sub-envs the episodes are shared out over, each in its own process when > 1 (SubprocVecEnv); the "
        "training sub-envs idle while an evaluation runs, so 2 fill 2 cores",
    )
    fidelity: str = F(
        "fast",
        choices=FIDELITIES,
        doc="fidelity of the periodic evaluation: fast, like the training env, so it is cheap",
    )
    randomize: int = F(-1, -1, 2, "-1: same as train.randomize")
    deterministic: bool = F(True, doc="evaluate the mean action, without exploration noise")
    at_start: bool = F(True, doc="also evaluate the untrained policy at step 0")
    keep_best: bool = F(
        False,
        doc="model.zip is the policy of the best periodic evaluation (the earliest of equals, the step-0 "
        "policy included) rather than the last: a fine-tune that does not improve on its start keeps the start",
    )


@dataclass
class CheckpointSection:
    freq: int = F(20_000, 0, BIG, "env steps (over all sub-envs) between checkpoints; 0 = only at the end")


@dataclass
class FinalEvalSection:
    """The harness run at the end (``knotenv.cli.evaluate``): trained policy vs. baseline, written to eval.json."""

    episodes: int = F(20, 0, 10**5, "episodes per policy; 0 = skip")
    fidelity: str = F(
        "standard", choices=FIDELITIES, doc="fidelity of the final evaluation: standard, the one that judges a knot"
    )
    transfer: bool = F(True, doc="also evaluate at train.fidelity and report the transfer gap")
    randomize: int = F(-1, -1, 2, "-1: same as train.randomize")
    seed: int = F(10_000, 0, 2**31 - 1, "evaluation seed (disjoint from training seeds)")
    baseline: str = F(
        "scripted-symmetric", check=_baseline, doc="policy evaluated beside the trained one: a built-in policy, or none"
    )
    workers: int = F(
        0,
        0,
        4096,
        "0: run the episodes in this process; N: on N Ray workers at train.ray_address (the .[ray] extra), "
        "with the same per-episode results",
    )
    rerun_episodes: int = F(0, 0, 10**5, "with --rerun: record only the first K episodes per policy; 0 = all")
    baseline_during_training: bool = F(
        False,
        doc="play the baseline's episodes while the policy trains, in one background process at nice 19 "
        "(they do not depend on the policy; the training sub-envs leave cores idle), so the final evaluation "
        "plays only the policy: same episodes and figures (knotenv/training/baseline_job.py); not with --rerun",
    )


@config_tree
class TrainConfig:
    train: RunSection
    residual: ResidualSection
    normalize: NormalizeSection
    ppo: PPOSection
    sac: SACSection
    bc: BCSection
    eval: EvalSection
    checkpoint: CheckpointSection
    final_eval: FinalEvalSection
    pixels: PixelsConfig = field(default_factory=PixelsConfig)  # cameras, with train.obs_mode pixels/state+pixels
    env: dict = field(default_factory=dict)  # dotted KnotEnvConfig overrides, e.g. {"task.time_limit": 1.0}

    @property
    def eval_randomize(self) -> int:
        return self.train.randomize if self.eval.randomize < 0 else self.eval.randomize

    @property
    def final_randomize(self) -> int:
        return self.train.randomize if self.final_eval.randomize < 0 else self.final_eval.randomize


# keys written into config.yaml for information only; ignored when a config is read back
DERIVED_KEYS = ("env_resolved",)


def _check_ray(t: RunSection, final_workers: int) -> None:
    from knotenv.distributed import check_address

    if t.vec_env != "ray" and t.ray_envs_per_actor != 0:
        raise ConfigError("train.ray_envs_per_actor is only used with train.vec_env=ray")
    if t.vec_env != "ray" and final_workers == 0 and t.ray_address != "local":
        raise ConfigError("train.ray_address is only used with train.vec_env=ray or final_eval.workers > 0")
    try:
        check_address(t.ray_address)
    except ValueError as e:
        raise ConfigError(f"train.ray_address: {e}") from None


def _check_bc(cfg: TrainConfig) -> None:
    t = cfg.train
    if cfg.bc.demos == 0:
        return
    if (t.algo, t.mode, t.obs_mode) != ("ppo", "full", "state"):
        raise ConfigError(
            "bc.demos > 0 clones the script into a PPO policy that controls everything from the state: it needs "
            f"train.algo=ppo, train.mode=full and train.obs_mode=state (got {t.algo}, {t.mode}, {t.obs_mode})"
        )
    if not cfg.normalize.obs or cfg.normalize.reward:
        raise ConfigError(
            "bc.demos > 0 needs normalize.obs=true and normalize.reward=false: the clone reads observations "
            "normalized by its demos' statistics, which stay fixed while PPO fine-tunes it"
        )
    if cfg.ppo.use_sde:
        raise ConfigError("bc.demos > 0 needs ppo.use_sde=false (the clone's exploration is a plain Gaussian)")


def validate(cfg: TrainConfig) -> TrainConfig:
    """Check every field and the cross-field rules; also builds the env configs to check ``env``."""
    check_tree(cfg)
    t, p = cfg.train, cfg.ppo
    validate_pixels(cfg.pixels)
    if t.obs_mode == "pixels" and cfg.normalize.obs:
        raise ConfigError("normalize.obs must be false with train.obs_mode='pixels' (images are not normalized)")
    if t.algo == "ppo":
        rollout = p.n_steps * t.n_envs
        if rollout < 2:
            raise ConfigError(f"ppo.n_steps * train.n_envs = {rollout} must be >= 2")
        if p.batch_size > rollout:
            raise ConfigError(f"ppo.batch_size={p.batch_size} must be <= ppo.n_steps * train.n_envs = {rollout}")
    if t.rollout == "async" and (
        (t.algo, t.obs_mode, p.use_sde) != ("ppo", "state", False) or t.vec_env not in ("subproc", "ray")
    ):
        raise ConfigError(
            "train.rollout=async needs train.algo=ppo, train.vec_env=subproc or ray, train.obs_mode=state and "
            f"ppo.use_sde=false (got {t.algo}, {t.vec_env}, {t.obs_mode}, use_sde={p.use_sde}); "
            "for the others set train.rollout=lockstep (SB3's own)"
        )
    _check_bc(cfg)
    if t.algo == "sac" and cfg.sac.batch_size > cfg.sac.buffer_size:
        raise ConfigError(f"sac.batch_size={cfg.sac.batch_size} must be <= sac.buffer_size={cfg.sac.buffer_size}")
    _check_ray(t, cfg.final_eval.workers)
    if not isinstance(cfg.env, dict):
        raise ConfigError(f"env must be a mapping of KnotEnvConfig overrides, got {cfg.env!r}")
    for fid in {t.fidelity, cfg.eval.fidelity, cfg.final_eval.fidelity}:
        try:
            make_config(dict(cfg.env), fidelity=fid)
        except ConfigError as e:
            raise ConfigError(f"env overrides (keys under env.): {e}") from None
    return cfg


def resolve(*sources: dict[str, Any] | str | Path | None) -> TrainConfig:
    """Defaults, then each source in order (a YAML path or a nested/dotted dict); validated."""
    cfg = TrainConfig()
    env: dict[str, Any] = {}
    for src in sources:
        if src is None:
            continue
        data = load_yaml(src) if isinstance(src, (str, Path)) else src
        if not isinstance(data, dict):
            raise ConfigError(f"a config source must be a mapping, got {type(data).__name__}")
        flat = flatten(copy.deepcopy(data))
        train_part: dict[str, Any] = {}
        for key, value in flat.items():
            head = key.split(".", 1)[0]
            if head in DERIVED_KEYS:
                continue
            if head == "env":
                if key == "env" and value in (None, {}):
                    continue
                if "." not in key:
                    raise ConfigError("env must be a mapping of KnotEnvConfig overrides, e.g. env.task.time_limit: 1.0")
                env[key.split(".", 1)[1]] = value
            else:
                train_part[key] = value
        apply_overrides(cfg, train_part)
    cfg.env = env
    return validate(cfg)


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in flat.items():
        d = out
        *head, last = key.split(".")
        for h in head:
            d = d.setdefault(h, {})
        d[last] = plain(value)
    return out


def to_resolved_dict(cfg: TrainConfig) -> dict[str, Any]:
    """Every field: the training sections, the env overrides and the full env config per fidelity used."""
    out = {
        sec.name: plain(dataclasses.asdict(getattr(cfg, sec.name)))
        for sec in dataclasses.fields(cfg)
        if sec.name != "env"
    }
    out["env"] = _nest(cfg.env)
    fids = dict.fromkeys([cfg.train.fidelity, cfg.eval.fidelity, cfg.final_eval.fidelity])
    out["env_resolved"] = {fid: plain(dataclasses.asdict(make_config(dict(cfg.env), fidelity=fid))) for fid in fids}
    return out


__all__ = ["TrainConfig", "resolve", "to_resolved_dict", "validate"]
