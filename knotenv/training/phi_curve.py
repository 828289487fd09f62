"""The learning curve of the knot potential φ: every checkpoint of a run, played for a few episodes.

    python -m knotenv.training.phi_curve RUN_DIR [--episodes 10] [--stochastic] [--json OUT]
        [--from-steps N] [--to-steps N]    # only the checkpoints in that range (e.g. those a resumed run added)

φ (:func:`knotenv.envs.rewards.potential`) is what the ``progress`` reward term differences: the mean clipped
winding around the target warps, +0.5 for the target class, +``w_seated`` when seated. Per checkpoint the
report gives the mean φ at reset and at the end, the mean of each episode's largest φ, the mean of the summed
``progress`` terms and the mean |wraps|, over the same episode seeds for every checkpoint. The env is built from
the run's own ``config.yaml`` (its env overrides: action mode, observation fields); episodes go through
:func:`knotenv.eval.episode.run_episode`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from knotenv.atomic import write_json_atomic
from knotenv.envs.knot import knot_task
from knotenv.envs.rewards import potential
from knotenv.eval.episode import run_episode
from knotenv.training import run_dir as rd


class PhiTracker:
    """Hook: φ after every step, the summed ``progress`` terms and the final wraps."""

    def on_reset(self, env, obs, info, policy):
        task = knot_task(env).cfg.task
        self.phi0 = potential(info["knot_class"], info["wraps"], False, task)  # as the env starts it
        self.phis, self.progress, self.wraps = [], 0.0, (0.0, 0.0)

    def on_step(self, env, obs, action, reward, info, policy):
        task = knot_task(env).cfg.task
        seated = info["knot_height"] < task.seated_height
        self.phis.append(potential(info["knot_class"], info["wraps"], seated, task))
        self.progress += float(info.get("reward_terms", {}).get("progress", 0.0))
        self.wraps = info["wraps"]


def checkpoints(run: Path, from_steps: int = 0, to_steps: int = 2**62) -> list[tuple[int, Path]]:
    """(steps, path) of the run's checkpoints with ``from_steps <= steps <= to_steps``, in order."""
    out = []
    for p in sorted((run / rd.CHECKPOINTS).glob(f"{rd.PREFIX}_*_steps.zip")):
        steps = int(p.stem.split("_")[1])
        if from_steps <= steps <= to_steps:
            out.append((steps, p))
    return sorted(out)


def curve(
    run: Path,
    episodes: int,
    deterministic: bool = True,
    seed: int = 10_000,
    steps_range: tuple[int, int] = (0, 2**62),
) -> list[dict]:
    import yaml

    from knotenv.policies.loading import load_policy
    from knotenv.training.config import resolve
    from knotenv.training.envs import make_env

    cfg = resolve(yaml.safe_load((run / "config.yaml").read_text()))
    env = make_env(cfg, cfg.train.fidelity, cfg.train.randomize)
    rows = []
    for steps, path in checkpoints(run, *steps_range):
        policy = load_policy(str(path), env)
        hook = PhiTracker()
        start, final, peak, prog, wraps, succ = [], [], [], [], [], 0
        for i in range(episodes):
            ep = run_episode(env, policy, seed=seed + i, hooks=[hook], deterministic=deterministic)
            start.append(hook.phi0)
            final.append(hook.phis[-1])
            peak.append(max(hook.phis))
            prog.append(hook.progress)
            wraps.append(float(np.mean(np.abs(hook.wraps))))
            succ += ep.success
        rows.append(
            {
                "steps": steps,
                "episodes": episodes,
                "phi_start_mean": float(np.mean(start)),
                "phi_final_mean": float(np.mean(final)),
                "phi_max_mean": float(np.mean(peak)),
                "progress_sum_mean": float(np.mean(prog)),
                "abs_wraps_final_mean": float(np.mean(wraps)),
                "successes": int(succ),
            }
        )
        r = rows[-1]
        print(
            f"{steps:8d} steps: phi final {r['phi_final_mean']:.3f} max {r['phi_max_mean']:.3f} "
            f"progress {r['progress_sum_mean']:.3f} |wraps| {r['abs_wraps_final_mean']:.3f} "
            f"success {succ}/{episodes}",
            flush=True,
        )
    env.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m knotenv.training.phi_curve", description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--stochastic", action="store_true", help="sample actions (default: the policy's mean)")
    p.add_argument("--json", type=Path, default=None, help="default: RUN/phi_curve.json")
    p.add_argument("--from-steps", type=int, default=0, help="skip checkpoints before this many steps")
    p.add_argument("--to-steps", type=int, default=2**62, help="skip checkpoints after this many steps")
    a = p.parse_args(argv)
    if not checkpoints(a.run):
        p.error(f"{a.run}: no checkpoints in {a.run / rd.CHECKPOINTS}")
    if not checkpoints(a.run, a.from_steps, a.to_steps):
        p.error(f"{a.run}: no checkpoint between {a.from_steps} and {a.to_steps} steps")
    rows = curve(a.run, a.episodes, deterministic=not a.stochastic, steps_range=(a.from_steps, a.to_steps))
    out = a.json or a.run / "phi_curve.json"
    write_json_atomic(out, {"run": str(a.run), "deterministic": not a.stochastic, "curve": rows})
    print(f"-> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
