"""The benchmark's rows: what each baseline trains, and the policy it hands to the harness.

A row runner takes the budget, a training seed and a work folder and returns the policy spec to evaluate with
the facts of its training (env steps, demos). The evaluation is the harness's, the same for every row
(:func:`evaluate_row`): the standard reset, held-out seeds, the budget's level and fidelity.

Rows of the symmetric suite:

* ``scripted``: the scripted knot (no training);
* ``bc-clean-N`` / ``bc-dart-N``: behaviour cloning from N scripted demos, without and with DART noise
  (knotenv/learning/bc.py; the demos of N are the first N of the largest budget's, per seed);
* ``bc-teacher-N`` (level 3 only): DART demos labelled by the script reading the noise-free observation
  (:class:`knotenv.learning.dart.PrivilegedExpert`), cloned from windows of ``bc_history`` observations with
  fresh tracker noise per pass (:mod:`knotenv.learning.distill`);
* ``bc-dagger-N`` (level 3 only): ``bc-teacher-N``, then one DAgger round: the student plays
  ``bc_dagger_episodes`` episodes, the teacher labels them, and the student is trained again on both;
* ``residual-ppo``: residual PPO on the script with a residual scale annealed from 0 (``residual.scale_start``).

PPO from scratch on the ladder's rungs and PPO with the reverse curriculum train with their own commands
(``train.py --config configs/ppo_ladder_*.yaml``, ``python -m knotenv.learning.reverse_curriculum``); the table
reads their records from docs/results (:func:`knotenv.benchmark.table.external_rows`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from knotenv.benchmark.budgets import Budget
from knotenv.eval.harness import evaluate_policy
from knotenv.knots import catalog
from knotenv.learning import bc, dart, distill
from knotenv.policies.history import history_space

DEMO_SEED = 50_000  # demo seeds of training seed s: DEMO_SEED + 100_000 * s + i (disjoint from the evaluation's)
DAGGER_SEED = 70_000  # DAgger round r of training seed s: DAGGER_SEED + 100_000 * s + 10_000 * r + i


@dataclass(frozen=True)
class Row:
    name: str
    kind: str  # scripted | bc | residual
    demos: int = 0
    sigma: float = 0.0
    privileged: bool = False  # demo labels from the script reading the noise-free observation
    dagger_rounds: int = 0  # DAgger rounds after the first student (privileged rows)

    @property
    def learned(self) -> bool:
        return self.kind != "scripted"


def suite_rows(suite: str, budget: Budget) -> list[Row]:
    if suite != "symmetric":
        raise ValueError(f"suite {suite!r} is not allowed; choose one of ['symmetric']")
    rows = [Row("scripted", "scripted")]
    for sigma, tag in ((0.0, "clean"), (budget.bc_sigma, "dart")):
        rows += [Row(f"bc-{tag}-{n}", "bc", n, sigma) for n in budget.bc_demos]
    if budget.randomize == 3:  # only level 3's observation is noisy, so only there does a teacher see more
        rows += [Row(f"bc-teacher-{n}", "bc", n, budget.bc_sigma, privileged=True) for n in budget.bc_demos]
        rows += [Row(f"bc-dagger-{n}", "bc", n, budget.bc_sigma, True, 1) for n in budget.bc_demos]
    rows.append(Row("residual-ppo", "residual"))
    return rows


def _demos(budget: Budget, sigma: float, seed: int, work: Path, privileged: bool = False) -> dart.Demos:
    """The largest budget's demos of this seed, noise and teacher, collected once and kept in ``work``."""
    spec = catalog.get("symmetric")
    n = max(budget.bc_demos)
    path = work / "demos" / f"{'teacher_' if privileged else ''}sigma{sigma:g}_s{seed}_n{n}.npz"
    if path.is_file():
        with np.load(path) as z:
            clean = z["clean_obs"] if "clean_obs" in z else None
            return dart.Demos(
                z["obs"], z["actions"], z["lengths"], z["successes"], z["seeds"], {"sigma": sigma}, 0.0, clean
            )
    d = dart.collect(
        n,
        sigma,
        env_id=spec.env_id,
        expert=spec.policy_name,
        seed=DEMO_SEED + 100_000 * seed,
        randomize=budget.randomize,
        fidelity=budget.fidelity,
        config=dict(budget.env) or None,
        workers=budget.workers,
        privileged=privileged,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    arrays = {"obs": d.obs, "actions": d.actions, "lengths": d.episode_lengths, "successes": d.successes}
    np.savez(tmp, seeds=d.seeds, **arrays, **({} if d.clean_obs is None else {"clean_obs": d.clean_obs}))
    tmp.replace(path)
    return d


def _student(demos: dart.Demos, budget: Budget, env, seed: int, out: Path, sigma: float):
    """Train the level-3 student on ``demos`` (clean observations): fresh noise per pass, a window."""
    u, passes = env.unwrapped, budget.bc_noise_passes
    sigma_mm = u.cfg.disturb.keypoint_noise * 1e3
    data = distill.noisy_history_demos(demos, u.obs_layout, sigma_mm, budget.bc_history, passes, seed)
    cfg = _bc_config(budget, sigma, seed, max(1, budget.bc_epochs // passes))
    model, vn, info = bc.clone(data, history_space(env.observation_space, budget.bc_history), env.action_space, cfg)
    path = bc.save(model, vn, out, {"demos": demos.summary(), "obs_history": budget.bc_history})
    return path, info


def _bc_config(budget: Budget, sigma: float, seed: int, epochs: int) -> bc.BCConfig:
    return bc.BCConfig(
        epochs=epochs,
        learning_rate=budget.bc_learning_rate,
        batch_size=budget.bc_batch_size,
        log_std_init=float(np.log(max(sigma, 0.02))),
        seed=seed,
    )


def _bc(row: Row, budget: Budget, seed: int, work: Path) -> dict:
    import gymnasium as gym

    demos = played = _demos(budget, row.sigma, seed, work, row.privileged).first(row.demos)
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity=budget.fidelity, config=dict(budget.env) or None)
    out, facts = work / f"{row.name}_s{seed}", {}
    if row.privileged:
        path, info = _student(demos, budget, env, seed, out, row.sigma)
        for r in range(row.dagger_rounds):  # the student plays, the teacher labels, the student learns again
            spec = catalog.get("symmetric")
            more = distill.dagger_demos(
                str(path),
                budget.bc_dagger_episodes,
                DAGGER_SEED + 100_000 * seed + 10_000 * r,
                env_id=spec.env_id,
                expert=spec.policy_name,
                randomize=budget.randomize,
                fidelity=budget.fidelity,
                config=dict(budget.env) or None,
            )
            facts.setdefault("dagger_student_successes", []).append(int(more.successes.sum()))
            facts["dagger_steps"] = facts.get("dagger_steps", 0) + int(more.episode_lengths.sum())
            demos = distill.concat([demos, more])
            path, info = _student(demos, budget, env, seed, out, row.sigma)
    else:
        cfg = _bc_config(budget, row.sigma, seed, budget.bc_epochs)
        model, vn, info = bc.clone(demos, env.observation_space, env.action_space, cfg)
        path = bc.save(model, vn, out, {"demos": demos.summary()})
    return {
        "policy": str(path),
        # the demos' steps as played (not their noisy copies), and the student's relabelled ones
        "env_steps": int(played.episode_lengths.sum()) + facts.get("dagger_steps", 0),
        "demos": played.episodes,
        "script_successes_in_demos": int(played.successes.sum()),
        "fit_mse": info["final_mse"],
        **facts,
    }


def _residual(row: Row, budget: Budget, seed: int, work: Path) -> dict:
    from knotenv.training.config import resolve
    from knotenv.training.trainer import train_model

    root = Path(__file__).resolve().parents[2] / "configs" / "ppo_residual.yaml"
    over = {
        "train.total_timesteps": budget.residual_steps,
        "train.seed": seed,
        "train.fidelity": budget.fidelity,
        "train.randomize": budget.randomize,
        "train.progress_bar": False,
        "train.verbose": 0,
        "residual.scale": budget.residual_scale,
        "residual.scale_start": 0.0,
        "residual.anneal_steps": budget.residual_steps,
        "eval.freq": 0,
        "checkpoint.freq": 0,
        "final_eval.episodes": 0,
        **budget.ppo,
        **{f"env.{k}": v for k, v in budget.env.items()},
    }
    run = work / f"{row.name}_s{seed}"
    model, _ = train_model(resolve(root, over), run)
    return {"policy": str(run / "model.zip"), "env_steps": int(model.num_timesteps), "demos": 0}


def train_row(row: Row, budget: Budget, seed: int, work: Path) -> dict:
    """Train one row for one seed; returns the policy spec and the facts of its training."""
    if row.kind == "scripted":
        return {"policy": catalog.get("symmetric").policy_name, "env_steps": 0, "demos": 0}
    if row.kind == "bc":
        return _bc(row, budget, seed, work)
    if row.kind == "residual":
        return _residual(row, budget, seed, work)
    raise ValueError(f"row kind {row.kind!r} is unknown")


def evaluate_row(policy: str, budget: Budget) -> dict:
    """The harness's figures of one policy (standard reset, seeds ``eval_seed``+), with the per-episode records."""
    return evaluate_policy(
        policy,
        catalog.get("symmetric").env_id,
        budget.eval_episodes,
        budget.eval_seed,
        randomize=budget.randomize,
        fidelity=budget.fidelity,
        config=dict(budget.env) or None,
        progress=False,
    )


__all__ = ["Row", "evaluate_row", "suite_rows", "train_row"]
