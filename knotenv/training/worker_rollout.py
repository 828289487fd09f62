"""One sub-env's whole async rollout column, collected inside its ``SubprocVecEnv`` worker.

An async rollout (:mod:`knotenv.training.async_rollout`) used to send each sub-env one action per env step
through its pipe. Each step then paid two pipe messages and two process wake-ups, and the learner's own
work on the shared cores. Within a rollout the policy's weights and VecNormalize's statistics are frozen,
so a worker can play its column alone. The learner sends each worker a :class:`ColumnSpec` (a numpy copy of
the policy, the frozen statistics and the column's random stream), and the worker answers with a
:class:`Column`. :class:`RolloutWorker` is the outermost wrapper of a training sub-env, and its
:meth:`~RolloutWorker.collect_rollout` runs in the worker through SB3's ``env_method``.

The loop does what SB3's worker and the learner did between them step by step, in the same order. The action
is drawn from the column's stream and clipped to the action space only for the env. The episode ends and
resets as SB3's ``_worker`` resets it, and a truncated episode's reward gets the value of its terminal
observation. With no exploration noise a rollout matches SB3's lockstep one to float rounding, and each
column replays in a fresh env of its seed (``tests/test_async_rollout.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import SubprocVecEnv

from knotenv.training.numpy_actor import NumpyActor


@dataclass
class ColumnSpec:
    """What a worker needs to play ``n_steps`` of one rollout column (all plain numpy, cheap to pickle)."""

    n_steps: int
    actor: NumpyActor
    rng_state: dict  # the column's numpy bit-generator state
    raw_obs: np.ndarray  # the observation the column starts from (raw, before normalization)
    episode_start: float  # 1.0 if that observation is a reset's
    ret: float  # the running discounted return for reward normalization
    gamma: float
    obs_norm: tuple | None = None  # (mean, var, epsilon, clip_obs) of the frozen VecNormalize, or None
    reward_norm: tuple | None = None  # (return var, epsilon, clip_reward), or None


@dataclass
class Column:
    """One rollout column, as the rollout buffer stores it, and the worker's state at its end."""

    observations: np.ndarray  # normalized, float32, (n_steps, obs_dim)
    raw_obs: np.ndarray  # raw, float64, the VecNormalize update's samples
    actions: np.ndarray
    rewards: np.ndarray  # normalized, with the truncation bootstrap
    episode_starts: np.ndarray
    values: np.ndarray
    log_probs: np.ndarray
    returns_seen: np.ndarray  # the running return after each step (reward normalization's samples)
    dones: np.ndarray
    done_infos: list  # (step, info) of each episode end, for SB3's episode-info buffer
    last_raw_obs: np.ndarray
    last_ret: float
    rng_state: dict


def call_each(venv, method: str, args: list) -> list:
    """``venv``'s sub-env ``i`` calls ``method(*args[i])``: all at once in a SubprocVecEnv's workers or a vec env
    with ``env_method_each`` (:class:`~knotenv.distributed.ray_vec_env.RayVecEnv`'s actors), else in turn."""
    sub = venv.unwrapped if hasattr(venv, "unwrapped") else venv
    if isinstance(sub, SubprocVecEnv):
        for remote, a in zip(sub.remotes, args, strict=True):
            remote.send(("env_method", (method, tuple(a), {})))
        return [remote.recv() for remote in sub.remotes]
    if hasattr(sub, "env_method_each"):
        return sub.env_method_each(method, [tuple(a) for a in args])
    return [sub.env_method(method, *a, indices=[i])[0] for i, a in enumerate(args)]


def frozen_obs_norm(vn) -> tuple | None:
    """A VecNormalize's observation statistics as :class:`ColumnSpec` and ``play_episodes`` take them (or None)."""
    if vn is None or not vn.norm_obs:
        return None
    return (vn.obs_rms.mean, vn.obs_rms.var, vn.epsilon, vn.clip_obs)


def _obs_normalizer(obs_norm):
    if obs_norm is None:
        return lambda x: np.asarray(x, dtype=np.float32)
    mean, var, eps, clip = obs_norm
    return lambda x: np.clip((x - mean) / np.sqrt(var + eps), -clip, clip).astype(np.float32)


class RolloutWorker(gym.Wrapper):
    """Pass-through wrapper whose :meth:`collect_rollout` plays a column where the env lives, and whose
    :meth:`play_episodes` plays deterministic evaluation episodes there."""

    def play_episodes(self, actor: NumpyActor, obs_norm, raw_obs: np.ndarray, n_episodes: int) -> list[tuple]:
        """``n_episodes`` episodes from ``raw_obs`` with the mean action, reset as SB3's worker resets.

        Returns one ``(steps from the start, Monitor's return, Monitor's length, info)`` per episode; ``info``
        is the episode's last info without its terminal observation."""
        norm, low, high = _obs_normalizer(obs_norm), self.action_space.low, self.action_space.high
        out, raw, k = [], np.array(raw_obs, dtype=np.float64), 0
        while len(out) < n_episodes:
            mean, _ = actor.mean_value(norm(raw))
            obs, _, terminated, truncated, info = self.env.step(np.clip(mean, low, high))
            k += 1
            if terminated or truncated:
                ep = info["episode"]
                out.append((k, float(ep["r"]), int(ep["l"]), {kk: v for kk, v in info.items() if kk != "episode"}))
                obs, _ = self.env.reset()
            raw = np.array(obs, dtype=np.float64)
        return out

    def collect_rollout(self, spec: ColumnSpec) -> Column:
        n, env = spec.n_steps, self.env
        rng = np.random.default_rng()
        rng.bit_generator.state = spec.rng_state
        low, high = self.action_space.low, self.action_space.high
        norm_obs = _obs_normalizer(spec.obs_norm)

        def norm_reward(r):
            if spec.reward_norm is None:
                return r
            var, eps, clip = spec.reward_norm
            return float(np.clip(r / np.sqrt(var + eps), -clip, clip))

        actor, dim = spec.actor, self.action_space.shape[0]
        raw = np.array(spec.raw_obs, dtype=np.float64)
        cols = {
            "observations": np.zeros((n, *raw.shape), np.float32),
            "raw_obs": np.zeros((n, *raw.shape)),
            "actions": np.zeros((n, dim), np.float32),
            "rewards": np.zeros(n, np.float32),
            "episode_starts": np.zeros(n, np.float32),
            "values": np.zeros(n, np.float32),
            "log_probs": np.zeros(n, np.float32),
            "returns_seen": np.zeros(n),
            "dones": np.zeros(n, bool),
        }
        done_infos = []
        start, ret = float(spec.episode_start), float(spec.ret)
        for k in range(n):
            obs = norm_obs(raw)
            action, value, log_prob = actor.act(obs, rng.standard_normal(dim))
            new_obs, reward, terminated, truncated, info = env.step(np.clip(action, low, high))
            done = terminated or truncated  # from here as SB3's SubprocVecEnv worker
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = new_obs
                new_obs, _ = env.reset()
            ret = ret * spec.gamma + reward
            cols["returns_seen"][k] = ret
            cols["raw_obs"][k] = raw
            r = norm_reward(reward)
            if done and info["TimeLimit.truncated"]:
                r += spec.gamma * actor.mean_value(norm_obs(np.asarray(info["terminal_observation"])))[1]
            if done:
                ret = 0.0
                done_infos.append((k, {key: v for key, v in info.items() if key != "terminal_observation"}))
            cols["observations"][k] = obs
            cols["actions"][k] = action
            cols["rewards"][k] = r
            cols["episode_starts"][k] = start
            cols["values"][k] = value
            cols["log_probs"][k] = log_prob
            cols["dones"][k] = done
            start = float(done)
            raw = np.array(new_obs, dtype=np.float64)
        return Column(**cols, done_infos=done_infos, last_raw_obs=raw, last_ret=ret, rng_state=rng.bit_generator.state)


__all__ = ["Column", "ColumnSpec", "RolloutWorker", "call_each", "frozen_obs_norm"]
