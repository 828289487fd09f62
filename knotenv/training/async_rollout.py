"""PPO rollouts without the sub-envs' lockstep (``train.rollout = "async"``).

SB3's ``collect_rollouts`` steps every sub-env once per vector step and waits for the slowest. Here an
episode's last env step holds the whole pull test (about 1.3 s of sim time; at fast fidelity 0.5-1 s of CPU,
a third of the episode's), so in lockstep the other sub-env's core idles for it: the main job kept only
1.29 of its 2 cores busy (docs/explanation/scaling.md). :class:`AsyncPPO` collects the same rollout, ``n_steps``
consecutive transitions of each sub-env in its own column of the rollout buffer, but each sub-env plays
its whole column alone in its worker process (:mod:`knotenv.training.worker_rollout`), at its own pace and
with no message per step. GAE, the PPO update and everything after the rollout are SB3's.

Three things differ from SB3's lockstep collection, all so that a run stays a function of its seed:

* **Each sub-env draws its exploration noise from its own numpy random stream** (seeded from the
  algorithm's seed and the sub-env's index), so the order in which sub-envs finish does not matter. The
  action comes from a numpy copy of the policy taken at the rollout's start
  (:mod:`knotenv.training.numpy_actor`).
* **VecNormalize's statistics are frozen during a rollout** and updated from the whole rollout at its end,
  column by column (SB3 updates them after every vector step). Observations and rewards are normalized with
  the statistics of the rollout's start; the return used for reward scaling is tracked per sub-env as in
  VecNormalize. While the statistics hold fewer samples than one rollout (the first rollout of a new run),
  the rollout is SB3's own lockstep one instead, so they settle step by step rather than normalizing a
  whole rollout by the reset observations alone.
* **The callbacks' ``on_step`` calls come after the columns are in**, one per vector step as in SB3, with
  ``num_timesteps`` counting up as it would have. The policy does not change within a rollout, so a
  periodic evaluation or checkpoint that falls inside it sees the same weights (and statistics) as
  before; a callback that stops training stops it at the rollout's end.

Needs a ``SubprocVecEnv`` or a ``RayVecEnv`` (its actors play the columns) of Box observations and actions
whose sub-envs are wrapped in
:class:`~knotenv.training.worker_rollout.RolloutWorker` (the trainer's ``make_vec_env(collector=True)``),
and SB3's MLP policy (no gSDE); other set-ups are refused by :func:`check_async`.
"""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecNormalize, unwrap_vec_wrapper

from knotenv.config import ConfigError
from knotenv.training.numpy_actor import NumpyActor, supports
from knotenv.training.worker_rollout import Column, ColumnSpec, call_each, frozen_obs_norm

SEED_STRIDE = 1_000_003  # per-sub-env streams: base * stride + index, never two sub-envs on one stream


def check_async(venv: VecEnv, policy=None) -> None:
    """Refuse a vec env (and policy) that async rollouts cannot drive, with the reason."""
    sub = venv.unwrapped if hasattr(venv, "unwrapped") else venv
    if not (isinstance(sub, SubprocVecEnv) or hasattr(sub, "env_method_each")):
        raise ConfigError(f"train.rollout=async needs train.vec_env=subproc or ray, not {type(sub).__name__}")
    if not isinstance(venv.observation_space, spaces.Box) or not isinstance(venv.action_space, spaces.Box):
        raise ConfigError("train.rollout=async needs Box observations and actions (train.obs_mode=state)")
    if not sub.has_attr("collect_rollout"):
        raise ConfigError("train.rollout=async needs sub-envs wrapped in RolloutWorker (make_vec_env(collector=True))")
    if policy is not None and not supports(policy):
        raise ConfigError("train.rollout=async needs SB3's MLP policy with a diagonal Gaussian (ppo.use_sde=false)")


class AsyncPPO(PPO):
    """PPO whose rollouts step each sub-env at its own pace; see the module docstring."""

    def _setup_learn(self, *args, **kwargs):
        check_async(self.env, self.policy)
        out = super()._setup_learn(*args, **kwargs)
        # learn() may have reset the envs: start from its observations, with fresh per-sub-env streams drawn
        # from the global torch stream (seeded by set_random_seed), so a resumed run is seeded too
        self._raw_obs = None
        base = int(th.randint(0, 2**31 - 1, (1,)).item())
        self._rng_states = [
            np.random.default_rng(base * SEED_STRIDE + i).bit_generator.state for i in range(self.n_envs)
        ]
        return out

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps: int) -> bool:
        sub = env.unwrapped  # a SubprocVecEnv or a RayVecEnv (check_async)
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

        self.policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        actor = NumpyActor(self.policy)  # the weights are fixed until the rollout's update
        obs_norm, reward_norm = frozen_obs_norm(vn), None
        if vn is not None and vn.norm_reward:
            reward_norm = (float(vn.ret_rms.var), vn.epsilon, vn.clip_reward)
        starts = np.asarray(self._last_episode_starts, dtype=np.float32)
        specs = [
            ColumnSpec(
                n_rollout_steps,
                actor,
                self._rng_states[i],
                self._raw_obs[i],
                float(starts[i]),
                float(self._returns[i]),
                self.gamma,
                obs_norm,
                reward_norm,
            )
            for i in range(n)
        ]
        cols: list[Column] = call_each(sub, "collect_rollout", [(spec,) for spec in specs])

        b = rollout_buffer
        for i, c in enumerate(cols):
            b.observations[:, i] = c.observations
            b.actions[:, i] = c.actions
            b.rewards[:, i] = c.rewards
            b.episode_starts[:, i] = c.episode_starts
            b.values[:, i] = c.values
            b.log_probs[:, i] = c.log_probs
            self._raw_obs[i] = c.last_raw_obs
            self._returns[i] = c.last_ret
            self._rng_states[i] = c.rng_state
        b.pos, b.full = n_rollout_steps, True
        dones = np.stack([c.dones for c in cols], axis=1)  # (n_steps, n_envs)
        by_step: dict[int, list] = {}  # the episode ends of each vector step, in sub-env order
        for c in cols:
            for k, info in c.done_infos:
                by_step.setdefault(k, []).append(info)
        for k in range(n_rollout_steps):  # the callbacks, one vector step at a time, as SB3 calls them
            self.num_timesteps += n
            infos = by_step.get(k, [])
            self._update_info_buffer(infos, np.ones(len(infos), dtype=bool))
            callback.update_locals({"infos": infos, "dones": dones[k]})
            if not callback.on_step():
                return False
        if vn is not None and vn.training:
            if vn.norm_obs:
                vn.obs_rms.update(np.concatenate([c.raw_obs for c in cols]))
            if vn.norm_reward:
                vn.ret_rms.update(np.concatenate([c.returns_seen for c in cols]))
            vn.returns = self._returns.copy()
            vn.old_obs = self._raw_obs.copy()
        last = self._normalized(vn, self._raw_obs)
        with th.no_grad():
            values = self.policy.predict_values(th.as_tensor(last, device=self.device))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones[-1])
        self._last_obs = last
        self._last_episode_starts = dones[-1].copy()
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    @staticmethod
    def _normalized(vn: VecNormalize | None, raw: np.ndarray) -> np.ndarray:
        return (vn.normalize_obs(raw) if vn is not None and vn.norm_obs else raw).astype(np.float32)


__all__ = ["AsyncPPO", "check_async"]
