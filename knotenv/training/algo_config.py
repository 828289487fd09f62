"""The algorithm sections of the training config: ``ppo``, ``sac`` and ``bc`` (see :mod:`.config`)."""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.configtree import ConfigError, F
from knotenv.learning.bc import ACTIVATIONS

BIG = 10**12


def check_net_arch(path: str, value) -> tuple[int, ...]:
    if not value or not all(float(v).is_integer() and 1 <= v <= 4096 for v in value):
        raise ConfigError(f"{path}={list(value)!r} must be a non-empty list of layer sizes, integers in [1, 4096]")
    return tuple(int(v) for v in value)


@dataclass
class PPOSection:
    learning_rate: float = F(3e-4, 1e-7, 1.0, doc="Adam learning rate (SB3's default)")
    n_steps: int = F(
        512, 2, 10**7, "rollout length per sub-env, env steps: about one and a half scripted-length episodes"
    )
    batch_size: int = F(128, 2, 10**7, "minibatch size, ≤ ppo.n_steps × train.n_envs")
    n_epochs: int = F(10, 1, 1000, doc="passes over each rollout per update (SB3's default)")
    gamma: float = F(0.99, 0.0, 1.0, doc="discount per env step of 10 ms: a horizon of about 100 steps, 1 s")
    gae_lambda: float = F(0.95, 0.0, 1.0, doc="GAE bias–variance trade-off (SB3's default)")
    clip_range: float = F(0.2, 0.0, 10.0, doc="clip range of the policy ratio (SB3's default)")
    ent_coef: float = F(0.0, 0.0, 1.0, doc="weight of the entropy bonus (SB3's default)")
    vf_coef: float = F(0.5, 0.0, 100.0, doc="weight of the value loss (SB3's default)")
    max_grad_norm: float = F(0.5, 0.0, 1000.0, doc="gradient clipping norm (SB3's default)")
    target_kl: float = F(0.0, 0.0, 10.0, "stop an update's epochs early above this KL; 0 = off")
    log_std_init: float = F(0.0, -10.0, 2.0, "initial log std of the Gaussian policy")
    use_sde: bool = F(False, doc="state-dependent (smooth) exploration noise")
    net_arch: tuple = F((64, 64), check=check_net_arch, doc="hidden layer sizes of the policy and value MLPs")
    activation: str = F("tanh", doc="hidden-layer activation of the MLPs (SB3's default: tanh)", choices=ACTIVATIONS)
    cnn_features_dim: int = F(256, 8, 4096, "pixel obs modes: output size of SB3's NatureCNN image encoder")
    value_warmup_rollouts: int = F(
        0,
        0,
        10**6,
        "the first N rollouts' updates train only the value function (the actor frozen): a policy cloned from "
        "demos (section bc) starts with a value head that knows nothing, and its first advantages would be noise",
    )


@dataclass
class SACSection:
    learning_rate: float = F(3e-4, 1e-7, 1.0, doc="Adam learning rate of actor and critics (SB3's default)")
    buffer_size: int = F(200_000, 100, 10**8, doc="replay buffer size, transitions")
    learning_starts: int = F(1000, 0, BIG, "env steps of warm-up before updates")
    batch_size: int = F(256, 1, 10**6, doc="minibatch size of each gradient step (SB3's default)")
    tau: float = F(0.005, 0.0, 1.0, doc="soft-update rate of the target critics (SB3's default)")
    gamma: float = F(0.99, 0.0, 1.0, doc="discount per env step of 10 ms: a horizon of about 100 steps, 1 s")
    train_freq: int = F(1, 1, 10**6, "env steps (per sub-env) between updates")
    gradient_steps: int = F(1, -1, 10**4, "-1: as many as env steps collected")
    ent_coef_auto: bool = F(True, doc="learn the entropy coefficient")
    ent_coef_init: float = F(0.01, 1e-8, 10.0, "initial (or fixed) entropy coefficient")
    log_std_init: float = F(-3.0, -10.0, 2.0, doc="initial log std of the actor: small initial noise (SB3's default)")
    net_arch: tuple = F((256, 256), check=check_net_arch, doc="hidden layer sizes of the actor and critics")


@dataclass
class BCSection:
    """Behaviour cloning before PPO (``bc.demos > 0``): DART demos of the scripted knot, then an MSE fit of the
    policy's actor (knotenv/learning/); PPO then fine-tunes the clone. Clean demos clone into a policy that
    compounds its errors (0/10 knots in the probe of issue 41); demos whose executed action carries noise of
    std ``sigma`` while the label stays the script's (Laskey et al. 2017) clone into one that recovers."""

    demos: int = F(0, 0, 10**6, "scripted demos to clone before PPO; 0 = no cloning (PPO from SB3's initialisation)")
    sigma: float = F(
        0.02,
        0.0,
        1.0,
        "DART noise std on the executed action (normalized action units): demos with small errors teach the clone "
        "to recover, which clean demos do not; a larger noise (0.05) clones a policy that never releases",
    )
    seed: int = F(50_000, 0, 2**31 - 1, "demo i uses seed seed+i (disjoint from the training, eval and final seeds)")
    workers: int = F(2, 1, 64, "processes that play the demos")
    epochs: int = F(200, 1, 10**5, "passes over the demos")
    learning_rate: float = F(1e-3, 1e-7, 1.0, "Adam's step size")
    batch_size: int = F(256, 1, 10**7, "samples per Adam step")


__all__ = ["BCSection", "PPOSection", "SACSection", "check_net_arch"]
