"""Async PPO rollouts (``train.rollout=async``): each sub-env's column is its own episode, seeded.

Unit: the config refuses set-ups the collector cannot drive. Contract: after a rollout, column ``i`` of
the rollout buffer holds ``n_steps`` consecutive transitions of sub-env ``i``, the same observations,
rewards and episode starts as replaying its actions in a fresh env of that seed; the normalization
statistics are updated from the whole rollout. End to end: a training run is a function of its seed.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from knotenv.config import ConfigError
from knotenv.training.config import resolve
from tests.test_train import CONFIGS, TINY

ASYNC = {**TINY, "train.rollout": "async", "train.vec_env": "subproc", "eval.freq": 0, "checkpoint.freq": 0}


@pytest.mark.parametrize(
    "over,words",
    [
        ({"train.vec_env": "dummy"}, "train.rollout=async needs"),
        ({"train.algo": "sac"}, "train.rollout=async needs"),
        ({"ppo.use_sde": True}, "use_sde"),
    ],
)
def test_async_rollout_refuses_what_it_cannot_drive(over, words):
    with pytest.raises(ConfigError, match=words):
        resolve(CONFIGS / "ppo_residual_async.yaml", {**ASYNC, **over})


def test_async_rollout_refuses_sub_envs_that_cannot_collect():
    """A SubprocVecEnv whose sub-envs lack RolloutWorker, or a policy the numpy actor does not cover, cannot
    play columns: refused before any step."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from knotenv.training.async_rollout import check_async
    from knotenv.training.worker_rollout import RolloutWorker

    bare = SubprocVecEnv([lambda: gym.make("Pendulum-v1")])
    wrapped = SubprocVecEnv([lambda: RolloutWorker(gym.make("Pendulum-v1"))])
    try:
        with pytest.raises(ConfigError, match="RolloutWorker"):
            check_async(bare)
        check_async(wrapped)
        from stable_baselines3 import PPO

        sde = PPO("MlpPolicy", wrapped, use_sde=True, n_steps=8, batch_size=8, device="cpu").policy
        with pytest.raises(ConfigError, match="MLP policy"):  # the numpy actor cannot play gSDE noise
            check_async(wrapped, sde)
    finally:
        bare.close()
        wrapped.close()


class _Keep:
    """Copies the rollout buffer and the observation statistics at the end of each rollout."""

    def __init__(self):
        from stable_baselines3.common.callbacks import BaseCallback

        keep = self
        self.bufs, self.stats = [], []

        class CB(BaseCallback):
            def _on_step(self):
                return True

            def _on_rollout_end(self):
                b = self.model.rollout_buffer
                keys = ("observations", "actions", "rewards", "episode_starts")
                keep.bufs.append({k: getattr(b, k).copy() for k in keys})
                vn = self.model.get_vec_normalize_env()
                keep.stats.append((vn.obs_rms.mean.copy(), vn.obs_rms.var.copy(), vn.obs_rms.count))

        self.cb = CB()


def test_each_buffer_column_is_its_sub_envs_own_episode():
    """Two rollouts of 70 steps per sub-env: the first in lockstep (fresh statistics), the second async.
    Replaying each column's actions in a fresh env of its seed gives the column's observations (the second
    rollout's normalized by the statistics of the first rollout's end: frozen), rewards and episode starts;
    50-step episodes, so auto-resets fall inside the rollouts."""
    from knotenv.training import trainer
    from knotenv.training.envs import make_env

    steps = 70
    over = {**ASYNC, "ppo.n_steps": steps, "ppo.batch_size": steps, "normalize.reward": False, "train.seed": 11}
    cfg = resolve(CONFIGS / "ppo_residual_async.yaml", {**over, "train.total_timesteps": 4 * steps})
    venv, _ = trainer._make_envs(cfg, seed=11)
    venv = trainer.normalize(venv, cfg, 0.995)
    model = trainer.build_model(cfg, venv, None)  # seeds the sub-envs train.seed + i
    keep = _Keep()
    try:
        model.learn(4 * steps, callback=keep.cb)
    finally:
        venv.close()
    assert model.num_timesteps == 4 * steps and len(keep.bufs) == 2
    mean, var, count = keep.stats[0]
    assert keep.stats[1][2] == pytest.approx(count + 2 * steps)  # the whole async rollout, added at its end
    for i in range(2):
        env = make_env(cfg, "fast", cfg.train.randomize)
        obs, _ = env.reset(seed=11 + i)
        start = 1.0
        for r, buf in enumerate(keep.bufs):
            for k in range(steps):
                if r == 1:
                    want = np.clip((obs - mean) / np.sqrt(var + 1e-8), -10, 10)
                    np.testing.assert_allclose(buf["observations"][k, i], want, rtol=1e-5, atol=1e-5)
                assert buf["episode_starts"][k, i] == start
                a = np.clip(buf["actions"][k, i], -1, 1)
                obs, rew, term, trunc, _ = env.step(a)
                if not trunc:  # a truncated step's reward carries the bootstrapped value
                    assert buf["rewards"][k, i] == pytest.approx(rew, rel=1e-5, abs=1e-8)
                start = float(term or trunc)
                if term or trunc:
                    obs, _ = env.reset()
            assert 1.0 in buf["episode_starts"][1:, i]  # the column did cross an episode boundary
        env.close()


def test_async_training_is_seeded(tmp_path):
    from knotenv.training.trainer import train_model
    from tests.test_train import probe_obs

    def train(seed, name):
        cfg = resolve(CONFIGS / "ppo_residual_async.yaml", {**ASYNC, "train.seed": seed, "train.total_timesteps": 128})
        model, _ = train_model(cfg, tmp_path / name)
        return model

    obs, _ = probe_obs()
    a, b, c = train(3, "a"), train(3, "b"), train(4, "c")
    pa, pb, pc = (m.predict(obs, deterministic=True)[0] for m in (a, b, c))
    np.testing.assert_array_equal(pa, pb)
    assert not np.array_equal(pa, pc)


def one_rollout(mode: str, extra: dict | None = None, n_steps: int = 120, quiet: bool = True) -> dict:
    """One ``n_steps`` rollout per sub-env with frozen statistics (so async from the first rollout); ``quiet``: no
    exploration to speak of (std e^-30). ``extra``: more overrides (e.g. another vec env)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from knotenv.training import trainer

    over = {**ASYNC, "train.rollout": mode, "ppo.n_steps": n_steps, "ppo.batch_size": n_steps, **(extra or {})}
    if quiet:
        over["ppo.log_std_init"] = -10.0
    cfg = resolve(CONFIGS / "ppo_residual_async.yaml", {**over, "train.seed": 5})
    venv, _ = trainer._make_envs(cfg, seed=5)
    venv = trainer.normalize(venv, cfg, 0.995)
    venv.training = False  # the same (initial) statistics in both modes
    model = trainer.build_model(cfg, venv, None)
    if quiet:
        with th.no_grad():  # std e^-30: the noise is below float32 resolution, so both modes act on the mean alone
            model.policy.log_std.fill_(-30.0)
    out = {}

    class CB(BaseCallback):
        def _on_step(self):
            return True

        def _on_rollout_end(self):
            b = self.model.rollout_buffer
            for k in ("episode_starts", "observations", "actions", "rewards", "values", "log_probs", "returns"):
                out[k] = getattr(b, k).copy()

    try:
        model.learn(2 * n_steps, callback=CB())
    finally:
        venv.close()
    return out


def test_async_rollout_collects_what_the_lockstep_one_does():
    """Same policy, same seeds, no exploration noise to speak of: the same episodes in the same columns, and
    the same transitions. With std e^-10 the two modes' different noise draws (each sub-env's own stream)
    set the contact physics drifting (86 % of rows within 0.05, one reward off by 0.18); with e^-30 only
    float rounding differs (numpy actor against torch's batched forward), measured 1e-7."""
    a, b = one_rollout("lockstep"), one_rollout("async")
    np.testing.assert_array_equal(a["episode_starts"], b["episode_starts"])
    assert 1.0 in a["episode_starts"][1:]  # 50-step episodes: the columns cross resets
    # a column shifted by one step or swapped with the other sub-env's would differ by far more
    np.testing.assert_allclose(a["observations"], b["observations"], atol=0.01)
    np.testing.assert_allclose(a["rewards"], b["rewards"], atol=0.01)
    np.testing.assert_allclose(a["values"], b["values"], atol=0.01)
    np.testing.assert_allclose(a["returns"], b["returns"], atol=0.01)


def test_evaluation_in_the_workers_matches_sb3s_evaluate_policy():
    """The periodic evaluation's sub-envs play their episodes alone (callbacks.evaluate_in_workers): from the
    same seeded envs and statistics, the first evaluation gives SB3's episodes (returns, lengths, successes)."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from knotenv.training import trainer
    from knotenv.training.callbacks import evaluate_in_workers
    from knotenv.training.envs import make_vec_env

    cfg = resolve(CONFIGS / "ppo_residual_async.yaml", {**ASYNC, "train.seed": 7})
    out = []
    for play in ("sb3", "workers"):
        venv = make_vec_env(cfg, 2, "fast", 1, seed=7, vec_env="dummy", collector=True)
        venv = trainer.normalize(venv, cfg, 0.995, training=False)
        venv.obs_rms.mean[:] = 0.1  # statistics off their defaults, so a normalization slip would show
        venv.obs_rms.var[:] = 2.0
        model = trainer.build_model(cfg, venv, None)
        succ = []

        def cb(locals_, _globals, succ=succ):
            if locals_["done"]:
                succ.append(locals_["info"].get("is_success"))

        fn = evaluate_policy if play == "sb3" else evaluate_in_workers
        rewards, lengths = fn(
            model, venv, n_eval_episodes=3, deterministic=True, return_episode_rewards=True, callback=cb
        )
        out.append((rewards, lengths, succ))
        venv.close()
    (r0, l0, s0), (r1, l1, s1) = out
    assert l0 == l1 and s0 == s1 and len(l0) == 3
    np.testing.assert_allclose(r0, r1, rtol=1e-4, atol=1e-4)
