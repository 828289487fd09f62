"""SB3 callbacks for the run folder: atomic checkpoints, a resumable success-rate eval, throughput.

SB3 callback frequencies count *calls*, one per vector step, i.e. ``n_envs`` env
steps; the constructors here take frequencies in env steps and divide.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from unittest import mock

import numpy as np
from gymnasium import spaces
from stable_baselines3.common import callbacks as sb3_callbacks
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecNormalize, unwrap_vec_wrapper

from knotenv.training import run_dir as rd

BEST_DIR = "best"  # the policy of the best periodic evaluation (eval.keep_best)


def per_call(freq_steps: int, n_envs: int) -> int:
    """Env-step frequency → callback-call frequency (0 stays 0 = off)."""
    return 0 if freq_steps <= 0 else max(freq_steps // n_envs, 1)


def save_checkpoint(model, run_dir: str | Path) -> tuple[Path, Path | None]:
    """Model + VecNormalize stats (if any) as ``checkpoints/model_<N>_steps.*``, atomically."""
    zip_path, vn_path = rd.checkpoint_paths(run_dir, model.num_timesteps)
    vn = model.get_vec_normalize_env()
    if vn is not None:  # stats first: a checkpoint zip never exists without its stats
        rd.save_vecnormalize(vn, vn_path)
    rd.save_model(model, zip_path)
    return zip_path, vn_path if vn is not None else None


class AtomicCheckpointCallback(BaseCallback):
    """Like SB3's CheckpointCallback with ``save_vecnormalize=True``, but every file is written atomically."""

    def __init__(self, run_dir: str | Path, freq_steps: int, n_envs: int, verbose: int = 0):
        super().__init__(verbose)
        self.run_dir = Path(run_dir)
        self.save_freq = per_call(freq_steps, n_envs)

    def _on_step(self) -> bool:
        if self.save_freq and self.n_calls % self.save_freq == 0:
            path, _ = save_checkpoint(self.model, self.run_dir)
            if self.verbose:
                print(f"checkpoint: {path}")
        return True


class SuccessEvalCallback(EvalCallback):
    """EvalCallback that logs ``eval/success_rate`` and keeps ``eval/evaluations.npz`` across a resume.

    With ``at_start`` the untrained policy is evaluated once at step 0, so the
    learning curve starts from where the policy started.

    SB3 writes the ``.npz`` with ``np.savez`` in place; here it writes to a
    temporary name that is then moved over the real file. On resume the earlier
    evaluations are read back so the learning curve covers the whole run.
    """

    def __init__(
        self,
        eval_env,
        run_dir: str | Path,
        freq_steps: int,
        n_envs: int,
        n_eval_episodes: int,
        deterministic: bool = True,
        at_start: bool = True,
        verbose: int = 1,
        keep_best: bool = False,
    ):
        self.at_start = at_start
        self.npz_path = Path(run_dir) / "eval" / "evaluations.npz"
        self.keep_best = keep_best
        self.best_dir = Path(run_dir) / BEST_DIR
        best = rd.read_json(self.best_dir / "best.json") if keep_best else None
        self.best_success = -1.0 if best is None else float(best["success_rate"])
        super().__init__(
            eval_env,
            n_eval_episodes=n_eval_episodes,
            eval_freq=per_call(freq_steps, n_envs),
            log_path=str(self.npz_path.parent),
            deterministic=deterministic,
            verbose=verbose,
            warn=False,
        )
        self.log_path = str(self.npz_path.parent / ".evaluations.tmp")  # np.savez appends .npz
        if self.npz_path.is_file():
            self._load_previous()

    def _load_previous(self) -> None:
        with np.load(self.npz_path) as d:
            self.evaluations_timesteps = [int(t) for t in d["timesteps"]]
            self.evaluations_results = [list(r) for r in d["results"]]
            self.evaluations_length = [list(r) for r in d["ep_lengths"]]
            if "successes" in d:
                self.evaluations_successes = [list(map(bool, s)) for s in d["successes"]]

    def _in_workers(self) -> bool:
        """Whether the eval sub-envs can play their episodes alone (:func:`evaluate_in_workers`)."""
        from knotenv.training.numpy_actor import supports

        env = self.eval_env
        return (
            self.deterministic
            and isinstance(env.observation_space, spaces.Box)
            and supports(self.model.policy)
            and env.has_attr("play_episodes")
        )

    def _on_training_start(self) -> None:
        # one evaluation of the untrained policy (a residual policy then shows its base's level)
        if self.at_start and self.eval_freq > 0 and self.num_timesteps == 0 and not self.evaluations_timesteps:
            self._on_step()  # n_calls is 0 here, so the frequency test passes

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0 and self._in_workers():
            with mock.patch.object(sb3_callbacks, "evaluate_policy", evaluate_in_workers):
                cont = super()._on_step()
        else:
            cont = super()._on_step()
        tmp = self.log_path + ".npz"
        if os.path.exists(tmp):
            os.replace(tmp, self.npz_path)
            if self.keep_best and self.evaluations_successes:
                self._maybe_keep(float(np.mean(self.evaluations_successes[-1])))
        return cont

    def _maybe_keep(self, success: float) -> None:
        """Save the policy as ``best/`` when its evaluation beats every earlier one (ties keep the earlier)."""
        if success <= self.best_success:
            return
        self.best_success = success
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            rd.save_vecnormalize(vn, self.best_dir / "vecnormalize.pkl")
        rd.save_model(self.model, self.best_dir / "model.zip")
        rd.write_json(self.best_dir / "best.json", {"timesteps": int(self.num_timesteps), "success_rate": success})
        if self.verbose:
            print(f"best so far: {100 * success:.0f} % at {self.num_timesteps} steps -> {self.best_dir}")


class ResidualScaleSchedule(BaseCallback):
    """Moves the residual scale of every training sub-env linearly from ``start`` to ``end`` over ``steps``.

    Set at each rollout's start (the scale holds for a whole rollout). The sub-envs' ``ResidualAction`` is
    reached through ``env_method``, which SB3 resolves through the wrappers (``get_wrapper_attr``).
    """

    def __init__(self, start: float, end: float, steps: int, verbose: int = 0):
        super().__init__(verbose)
        self.start, self.end, self.steps = float(start), float(end), int(steps)

    def scale_at(self, t: int) -> float:
        if self.steps <= 0 or t >= self.steps:
            return self.end
        return self.start + (self.end - self.start) * t / self.steps

    def _apply(self) -> None:
        scale = self.scale_at(self.model.num_timesteps)
        self.model.get_env().env_method("set_scale", scale)
        self.logger.record("train/residual_scale", scale)

    def _on_training_start(self) -> None:
        self._apply()

    def _on_rollout_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        return True


class ValueWarmup(BaseCallback):
    """The first ``rollouts`` rollouts' updates train only the value function: the actor's weights are frozen.

    A policy cloned from demos starts with a critic that knows nothing; PPO's first advantages would then be
    noise, and updating the actor on them moves a good policy at random. Freezing the actor (its parameters
    get no gradient, so Adam leaves them as they are) while the critic fits the clone's returns avoids that.
    """

    def __init__(self, rollouts: int, verbose: int = 0):
        super().__init__(verbose)
        self.rollouts = int(rollouts)
        self.seen = 0

    def _actor_params(self):
        pol = self.model.policy
        return [*pol.mlp_extractor.policy_net.parameters(), *pol.action_net.parameters(), pol.log_std]

    def _set_frozen(self, frozen: bool) -> None:
        for prm in self._actor_params():
            prm.requires_grad_(not frozen)

    def _on_training_start(self) -> None:
        already = self.model.num_timesteps // max(self.model.n_steps * self.model.n_envs, 1)
        self.seen = int(already)
        self._set_frozen(self.seen < self.rollouts)

    def _on_rollout_end(self) -> None:  # the update of this rollout follows
        self.seen += 1
        frozen = self.seen <= self.rollouts
        self._set_frozen(frozen)
        if self.verbose and self.seen == self.rollouts + 1:
            print(f"value warm-up done after {self.rollouts} rollouts; the actor trains from now on")

    def _on_training_end(self) -> None:
        self._set_frozen(False)

    def _on_step(self) -> bool:
        return True


def evaluate_in_workers(model, env, n_eval_episodes, callback=None, **_) -> tuple[list, list]:
    """SB3's ``evaluate_policy`` (deterministic, episode rewards and lengths) with each eval sub-env playing its
    share of the episodes alone, from a numpy copy of the policy, with no message per step.

    As SB3 does: the envs are reset first, sub-env ``i`` plays ``(n + i) // n_envs`` episodes, the returns and
    lengths are Monitor's, and ``callback`` sees each episode's last info (the success buffer). The episodes are
    listed in the order SB3 would finish them (by step, then sub-env). Unlike SB3, a sub-env stops at its last
    episode instead of stepping on until the others finish theirs, so the next evaluation's episodes (reset with
    the env's own random stream) can differ from the ones SB3 would play: the same seed still gives the same ones.
    """
    from knotenv.training.numpy_actor import NumpyActor
    from knotenv.training.worker_rollout import call_each, frozen_obs_norm

    vn = unwrap_vec_wrapper(env, VecNormalize)
    raw = env.reset()
    if vn is not None:
        raw = vn.get_original_obs()  # the workers normalize with the (synced) statistics themselves
    obs_norm = frozen_obs_norm(vn)
    actor, n = NumpyActor(model.policy), env.num_envs
    targets = [(n_eval_episodes + i) // n for i in range(n)]
    played = call_each(env, "play_episodes", [(actor, obs_norm, raw[i], targets[i]) for i in range(n)])
    episodes = sorted((k, i, r, length, info) for i, eps in enumerate(played) for k, r, length, info in eps)
    for *_, info in episodes:
        if callback is not None:
            callback({"info": info, "done": True}, {})
    return [e[2] for e in episodes], [e[3] for e in episodes]


def _cpu(proc) -> float:
    """User + system CPU seconds of one ``psutil.Process``."""
    return sum(proc.cpu_times()[:2])


def _cpu_seconds() -> float:
    """User + system CPU time of this process and all its live descendants."""
    import psutil

    me = psutil.Process()
    total = _cpu(me)
    for child in me.children(recursive=True):
        try:
            total += _cpu(child)
        except psutil.Error:
            pass
    return total


def _own_cpu_seconds() -> float:
    """User + system CPU time of this process alone (the learner: policy inference, rollout buffer, updates)."""
    import psutil

    return _cpu(psutil.Process())


def _worker_cpu_seconds(venv) -> float | None:
    """CPU time of a ``SubprocVecEnv``'s worker processes (the training sub-envs); None for other vec envs."""
    import psutil

    procs = getattr(getattr(venv, "unwrapped", venv), "processes", None)
    if not procs:
        return None
    try:
        return sum(_cpu(psutil.Process(p.pid)) for p in procs)
    except psutil.Error:
        return None


class ThroughputCallback(BaseCallback):
    """Env steps per wall second over the whole ``learn`` call (callbacks included).

    Also per CPU second (this process plus its children, e.g. SubprocVecEnv
    workers): on a shared machine that is closer to what an idle core would do; and per wall second after
    the first rollout's end (``steps_per_s_after_first``: with ``train.rollout=async`` a new run's first
    rollout steps in lockstep, knotenv/training/async_rollout.py). ``cpu_s_learner`` is this process alone and
    ``cpu_s_envs`` the training sub-envs' worker processes (``SubprocVecEnv`` only, else None); the rest of
    ``cpu_s`` is other children (evaluation envs, the baseline's background evaluation).
    """

    def __init__(self):
        super().__init__()
        self.t0 = 0.0
        self.c0 = 0.0
        self.cpu_s = 0.0
        self.steps_per_cpu_s = float("nan")
        self.steps0 = 0
        self.steps_per_s = float("nan")
        self.wall_s = 0.0
        self.first = None  # (num_timesteps, perf_counter) at the first rollout's end
        self.steps_per_s_after_first = float("nan")
        self.cpu_s_learner = 0.0
        self.cpu_s_envs: float | None = None
        self._c0_learner = 0.0
        self._c0_envs: float | None = None

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()
        self.c0 = _cpu_seconds()
        self._c0_learner = _own_cpu_seconds()
        self._c0_envs = _worker_cpu_seconds(self.training_env)
        self.steps0 = self.model.num_timesteps
        self.first = None

    def _on_rollout_end(self) -> None:
        if self.first is None:
            self.first = (self.model.num_timesteps, time.perf_counter())

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.wall_s = time.perf_counter() - self.t0
        self.cpu_s = _cpu_seconds() - self.c0
        self.cpu_s_learner = _own_cpu_seconds() - self._c0_learner
        envs = _worker_cpu_seconds(self.training_env)
        self.cpu_s_envs = None if envs is None or self._c0_envs is None else envs - self._c0_envs
        n = self.model.num_timesteps - self.steps0
        self.steps_per_s = n / self.wall_s if self.wall_s > 0 else float("nan")
        self.steps_per_cpu_s = n / self.cpu_s if self.cpu_s > 0 else float("nan")
        if self.first is not None and self.model.num_timesteps > self.first[0]:
            dt = time.perf_counter() - self.first[1]
            self.steps_per_s_after_first = (self.model.num_timesteps - self.first[0]) / dt


__all__ = ["AtomicCheckpointCallback", "SuccessEvalCallback", "ThroughputCallback", "per_call", "save_checkpoint"]
