"""The benchmark's budgets: how much each baseline may train, and how it is evaluated.

``smoke`` checks the whole pipeline in CI (every row trains and is evaluated, on 0.5 s episodes, in well under
3 minutes on 2 cores); its numbers mean nothing. ``full`` is the issue-41 protocol: standard fidelity, level 1,
200 evaluation episodes from the standard reset on held-out seeds 10000+, 3 training seeds per learned row.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Budget:
    name: str
    fidelity: str  # of the demos, the training and the evaluation (a clone does not transfer across fidelities)
    randomize: int
    eval_episodes: int
    eval_seed: int
    seeds: tuple[int, ...]  # training seeds per learned row (>= 3: IQM and bootstrap intervals)
    bc_demos: tuple[int, ...]  # the DeformableRavens protocol: 10 / 100 / 1000 demos
    bc_sigma: float  # DART noise of the noisy rows
    bc_epochs: int
    bc_batch_size: int
    bc_learning_rate: float
    bc_history: int  # bc-teacher rows: observations in the student's window (averages level 3's tracker noise)
    bc_noise_passes: int  # bc-teacher rows: copies of the demos, each with a fresh draw of the tracker noise
    bc_dagger_episodes: int  # bc-dagger rows: student episodes the teacher relabels in each DAgger round
    residual_steps: int
    residual_scale: float  # reached at the end of training, from 0 (residual.scale_start)
    env: dict = field(default_factory=dict)  # KnotEnvConfig overrides
    ppo: dict = field(default_factory=dict)  # training-config overrides of the residual row
    workers: int = 2  # processes that play the demos


FULL = Budget(
    name="full",
    fidelity="standard",
    randomize=1,
    eval_episodes=200,
    eval_seed=10_000,
    seeds=(0, 1, 2),
    bc_demos=(10, 100, 1000),
    bc_sigma=0.02,
    bc_epochs=200,  # issue 41's probe: 256-256 ReLU, Adam 1e-3, 200 epochs of MSE
    bc_batch_size=256,
    bc_learning_rate=1e-3,
    bc_history=4,  # 4 and 8 tied 36/40 and 32/40 at level 3 (fast, 100 demos); 1 tied 13/40
    bc_noise_passes=10,  # with bc_epochs // bc_noise_passes epochs: the same number of gradient steps
    bc_dagger_episodes=100,  # one round, as many episodes as the demos
    residual_steps=80_000,
    residual_scale=0.05,
)
# the same protocol cut to a pipeline check: level, seeds, DART noise and learning rates stay the full budget's
SMOKE = dataclasses.replace(
    FULL,
    name="smoke",
    fidelity="fast",
    eval_episodes=2,
    bc_demos=(1, 2),
    bc_epochs=2,
    bc_batch_size=64,
    bc_noise_passes=2,
    bc_dagger_episodes=1,
    residual_steps=64,
    env={"task.time_limit": 0.5},
    ppo={"ppo.n_steps": 32, "ppo.batch_size": 32, "ppo.n_epochs": 1, "ppo.net_arch": [16, 16]},
    workers=1,
)
BUDGETS = {"smoke": SMOKE, "full": FULL}


def get(name: str) -> Budget:
    if name not in BUDGETS:
        raise ValueError(f"budget {name!r} is not allowed; choose one of {list(BUDGETS)}")
    return BUDGETS[name]


__all__ = ["BUDGETS", "FULL", "SMOKE", "Budget", "get"]
