"""The config of PPO with the reverse curriculum (:mod:`knotenv.learning.reverse_curriculum`): typed sections,
each field with its range and meaning, read from YAML (``configs/ppo_reverse_curriculum.yaml``) and ``key=value``
overrides by :func:`resolve`."""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from knotenv.config.episode import CurriculumConfig
from knotenv.configtree import ConfigError, F, apply_overrides, check_tree, config_tree, flatten, load_yaml
from knotenv.knots import catalog


@dataclass
class RunSection:
    """What is trained, where and how long."""

    knot: str = F("symmetric", doc="catalogued knot (knotenv.knots.catalog) whose env and script are used")
    randomize: int = F(1, 0, 2, "randomization level of the demos and the training env")
    fidelity: str = F("fast", choices=("fast", "standard"), doc="physics fidelity of the demos and training")
    total_timesteps: int = F(300_000, 1, 10**9, "env steps over all sub-envs")
    n_envs: int = F(2, 1, 16, "sub-envs (one process; they share one curriculum schedule)")
    seed: int = F(0, 0, 2**31 - 1, "seeds torch, the envs and the curriculum's demo pick")
    torch_threads: int = F(1, 1, 64, "torch threads (1 is fastest for this small MLP on a shared CPU)")
    checkpoint_freq: int = F(20_000, 0, 10**9, "env steps between checkpoints (0: only at the end)")
    log_freq: int = F(2_048, 1, 10**9, "env steps between curriculum log rows")


@dataclass
class DemoSection:
    """The demonstrations the episodes start from (the script ties them; it is not part of the policy)."""

    count: int = F(20, 1, 10_000, "scripted demos tried (seeds seed, seed+1, ...); those that verify are kept")
    seed: int = F(50_000, 0, 2**31 - 1, "first demo seed (disjoint from the evaluation seeds)")
    path: str = F("", doc="demo bank to use instead of recording one ('' = record <run>/demos.npz)")


@dataclass
class PPOSection:
    """SB3 PPO hyper-parameters (their SB3 meaning)."""

    learning_rate: float = F(3e-4, 1e-7, 1.0, "Adam step size")
    n_steps: int = F(1024, 2, 10**6, "steps per sub-env per rollout")
    batch_size: int = F(256, 2, 10**6, "minibatch size")
    n_epochs: int = F(10, 1, 1000, "passes over each rollout")
    gamma: float = F(0.99, 0.0, 1.0, "discount per 10 ms step")
    gae_lambda: float = F(0.95, 0.0, 1.0, "GAE lambda")
    clip_range: float = F(0.2, 0.0, 1.0, "PPO clip range")
    ent_coef: float = F(0.0, 0.0, 1.0, "entropy bonus")
    log_std_init: float = F(-1.0, -10.0, 2.0, "initial log std of the Gaussian policy (normalized action units)")
    net_arch: tuple = F((256, 256), 1, 4096, "hidden layers of the actor and of the critic")


@dataclass
class FinalEvalSection:
    """The harness after training: standard reset, held-out seeds."""

    episodes: int = F(50, 0, 100_000, "episodes (0: no final evaluation)")
    seed: int = F(10_000, 0, 2**31 - 1, "episode i uses seed seed+i (held out from the demo seeds)")
    fidelity: str = F("fast", choices=("fast", "standard"), doc="fidelity of the final evaluation")


@config_tree
class RCConfig:
    run: RunSection
    demos: DemoSection
    curriculum: CurriculumConfig
    ppo: PPOSection
    final_eval: FinalEvalSection
    env: dict = field(default_factory=dict)  # dotted KnotEnvConfig overrides, e.g. {"action.mode": "delta"}


def resolve(*sources) -> RCConfig:
    """Defaults, then each source (a YAML path or a nested/dotted dict); every field checked."""
    from knotenv.config import make_config

    cfg = RCConfig()
    for src in sources:
        if src is None:
            continue
        data = load_yaml(src) if isinstance(src, (str, Path)) else copy.deepcopy(src)
        flat = flatten(data)
        env = {k.split(".", 1)[1]: v for k, v in flat.items() if k.startswith("env.")}
        apply_overrides(cfg, {k: v for k, v in flat.items() if not k.startswith("env.") and k != "env"})
        cfg.env.update(env)
    check_tree(cfg)
    if cfg.run.knot not in catalog.names():
        raise ConfigError(f"run.knot={cfg.run.knot!r} is not allowed; choose one of {catalog.names()}")
    make_config(dict(cfg.env), fidelity=cfg.run.fidelity)  # ConfigError naming a bad env field
    if cfg.env.get("start.mode", "reset") != "reset":
        raise ConfigError("env.start.mode must stay 'reset': the curriculum chooses the demo starts itself")
    return cfg


def to_plain(cfg: RCConfig) -> dict:
    out = {s.name: dataclasses.asdict(getattr(cfg, s.name)) for s in dataclasses.fields(cfg) if s.name != "env"}
    out["run"]["knot"] = cfg.run.knot
    out["ppo"]["net_arch"] = list(cfg.ppo.net_arch)
    out["env"] = dict(cfg.env)
    return out


__all__ = ["DemoSection", "FinalEvalSection", "PPOSection", "RCConfig", "RunSection", "resolve", "to_plain"]
