"""PPO rollouts without the sub-envs' lockstep (``train.rollout = "async"``).

SB3's ``collect_rollouts`` steps every sub-env once per vector step and waits for the slowest. Here an
episode's last env step holds the whole pull test (about 1.3 s of sim time; at fast fidelity 0.5-1 s of CPU,
a third of the episode's), so in lockstep the other sub-env's core idles for it: the main job kept only
1.29 of its 2 cores busy (docs/training.md). :class:`AsyncPPO` collects the same rollout, ``n_steps``
consecutive transitions of each sub-env in its own column of the rollout buffer, but sends a sub-env its
next action as soon as that sub-env has answered, so each sub-env runs at its own pace. GAE, the PPO
update and everything after the rollout are SB3's.

Two things differ from SB3's lockstep collection, both so that a run stays a function of its seed:

* **Each sub-env draws its exploration noise from its own random stream** (seeded from the algorithm's
  seed and the sub-env's index), so the order in which sub-envs answer does not matter. For SB3's MLP
  policy the action comes from a numpy copy of the weights (:mod:`knotenv.training.numpy_actor`, taken
  at each rollout's start) and a numpy stream per sub-env; other policies use torch and a torch stream.
* **VecNormalize's statistics are frozen during a rollout** and updated from the whole rollout at its end,
  column by column (SB3 updates them after every vector step, in arrival order here). Observations and
  rewards are normalized with the statistics of the rollout's start; the return used for reward scaling
  is tracked per sub-env as in VecNormalize. While the statistics hold fewer samples than one rollout
  (the first rollout of a new run), the rollout is SB3's own lockstep one instead, so they settle step by
  step rather than normalizing a whole rollout by the reset observations alone.

Needs a ``SubprocVecEnv`` of Box observations and actions (the state observation of the main job); other
set-ups are refused by :func:`check_async`.
"""

from __future__ import annotations

from multiprocessing.connection import wait

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecNormalize, unwrap_vec_wrapper

from knotenv.config import ConfigError
from knotenv.training.numpy_actor import NumpyActor, supports

SEED_STRIDE = 1_000_003  # per-sub-env torch streams: base * stride + index, never two sub-envs on one stream


def check_async(venv: VecEnv) -> None:
    """Refuse a vec env that async rollouts cannot drive, with the reason."""
    sub = venv.unwrapped if hasattr(venv, "unwrapped") else venv
    if not isinstance(sub, SubprocVecEnv):
        raise ConfigError(f"train.rollout=async needs train.vec_env=subproc, not {type(sub).__name__}")
    if not isinstance(venv.observation_space, spaces.Box) or not isinstance(venv.action_space, spaces.Box):
        raise ConfigError("train.rollout=async needs Box observations and actions (train.obs_mode=state)")


class AsyncPPO(PPO):
    """PPO whose rollouts step each sub-env at its own pace; see the module docstring."""

    def _setup_learn(self, *args, **kwargs):
        check_async(self.env)
        out = super()._setup_learn(*args, **kwargs)
        # learn() may have reset the envs: start from its observations, with fresh per-sub-env streams drawn
        # from the global torch stream (seeded by set_random_seed), so a resumed run is seeded too
        self._raw_obs = None
        base = int(th.randint(0, 2**31 - 1, (1,)).item())
        keep = th.get_rng_state()
        self._rng_states = []
        for i in range(self.n_envs):
            th.manual_seed(base * SEED_STRIDE + i)
            self._rng_states.append(th.get_rng_state())
        th.set_rng_state(keep)
        self._np_streams = [np.random.default_rng(base * SEED_STRIDE + i) for i in range(self.n_envs)]
        self._actor = None
        return out

    def _act(self, i: int, obs: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Action, value and log-probability for sub-env ``i`` from its own random stream."""
        if self._actor is not None:
            eps = self._np_streams[i].standard_normal(self.action_space.shape[0])
            return self._actor.act(obs, eps)
        states = self._rng_states
        keep = th.get_rng_state()
        th.set_rng_state(states[i])
        with th.no_grad():
            action, value, log_prob = self.policy(th.as_tensor(obs[None], device=self.device))
        states[i] = th.get_rng_state()
        th.set_rng_state(keep)
        return action.cpu().numpy()[0], float(value.flatten()[0]), float(log_prob.flatten()[0])

    def _value(self, obs: np.ndarray) -> float:
        if self._actor is not None:
            return self._actor.mean_value(obs)[1]
        with th.no_grad():
            return self.policy.predict_values(th.as_tensor(obs[None], device=self.device))[0]

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps: int) -> bool:  # noqa: C901
        sub: SubprocVecEnv = env.unwrapped
        vn: VecNormalize | None = unwrap_vec_wrapper(env, VecNormalize)
        n = env.num_envs
        if vn is not None and vn.training and vn.norm_obs and vn.obs_rms.count < n_rollout_steps * n:
            # Fresh statistics (a new run): frozen, they would hold only the reset observations for a whole
            # rollout (near-zero variances, every observation clipped), so this rollout steps in lockstep and
            # VecNormalize updates them step by step, as SB3 does.
            ok = super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
            self._raw_obs = np.array(vn.old_obs, dtype=np.float64)
            self._returns = np.array(vn.returns, dtype=np.float64)
            return ok
        if getattr(self, "_raw_obs", None) is None:
            # the raw observations of learn()'s reset (VecNormalize keeps them; without it they are raw)
            self._raw_obs = np.array(vn.old_obs if vn is not None else self._last_obs, dtype=np.float64)
            self._returns = np.zeros(n) if vn is None else np.array(vn.returns, dtype=np.float64)

        def norm_obs(x):
            return vn.normalize_obs(x).astype(np.float32) if vn is not None and vn.norm_obs else x.astype(np.float32)

        def norm_reward(r):
            if vn is None or not vn.norm_reward:
                return r
            return float(np.clip(r / np.sqrt(vn.ret_rms.var + vn.epsilon), -vn.clip_reward, vn.clip_reward))

        self.policy.set_training_mode(False)
        # the weights are fixed until the rollout's update: one numpy copy serves all its steps
        self._actor = NumpyActor(self.policy) if supports(self.policy) else None
        rollout_buffer.reset()
        callback.on_rollout_start()
        raw_seen = np.zeros((n_rollout_steps, n, *self._raw_obs.shape[1:]))
        returns_seen = np.zeros((n_rollout_steps, n))
        pos = np.zeros(n, dtype=int)
        starts = np.asarray(self._last_episode_starts, dtype=np.float32).copy()
        pending: dict = {}
        low, high = self.action_space.low, self.action_space.high

        def send(i):
            obs = norm_obs(self._raw_obs[i])
            action, value, log_prob = self._act(i, obs)
            pending[sub.remotes[i]] = (i, obs, action, value, log_prob)
            sub.remotes[i].send(("step", np.clip(action, low, high)))

        for i in range(n):
            send(i)
        done_last = np.zeros(n, dtype=bool)
        steps_here = 0
        while pending:
            for remote in sorted(wait(list(pending)), key=lambda r: pending[r][0]):
                i, obs, action, value, log_prob = pending.pop(remote)
                new_obs, reward, done, info, reset_info = remote.recv()
                self.num_timesteps += 1
                steps_here += 1
                self._returns[i] = self._returns[i] * self.gamma + reward
                returns_seen[pos[i], i] = self._returns[i]
                raw_seen[pos[i], i] = self._raw_obs[i]
                r = norm_reward(reward)
                if done and info.get("terminal_observation") is not None and info.get("TimeLimit.truncated", False):
                    r += self.gamma * float(self._value(norm_obs(np.asarray(info["terminal_observation"]))))
                if done:
                    self._returns[i] = 0.0
                b, k = rollout_buffer, pos[i]
                b.observations[k, i] = obs
                b.actions[k, i] = action
                b.rewards[k, i] = r
                b.episode_starts[k, i] = starts[i]
                b.values[k, i] = value
                b.log_probs[k, i] = log_prob
                starts[i] = float(done)
                done_last[i] = done
                self._raw_obs[i] = new_obs
                pos[i] += 1
                self._update_info_buffer([info], np.array([done]))
                if pos[i] < n_rollout_steps:
                    send(i)
                if steps_here % n == 0:  # callbacks count vector steps (their frequencies are per sub-env)
                    callback.update_locals(locals())
                    if not callback.on_step():
                        for rem in list(pending):  # drain what is in flight so the workers stay in step
                            pending.pop(rem)
                            rem.recv()
                        return False
        rollout_buffer.pos, rollout_buffer.full = n_rollout_steps, True
        if vn is not None and vn.training:
            if vn.norm_obs:
                vn.obs_rms.update(raw_seen.transpose(1, 0, *range(2, raw_seen.ndim)).reshape(-1, *raw_seen.shape[2:]))
            if vn.norm_reward:
                vn.ret_rms.update(returns_seen.T.reshape(-1))
            vn.returns = self._returns.copy()
            vn.old_obs = self._raw_obs.copy()
        last = norm_obs(self._raw_obs)
        with th.no_grad():
            values = self.policy.predict_values(th.as_tensor(last, device=self.device))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=done_last)
        self._last_obs = last
        self._last_episode_starts = starts.astype(bool)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True


__all__ = ["AsyncPPO", "check_async"]
