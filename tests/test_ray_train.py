"""SB3 rollouts in Ray actors: the same trajectories as DummyVecEnv, the same training, checkpoints and resume.

A local Ray runtime with 2 CPUs is started once for the module and shut down after it.
"""

from __future__ import annotations

import importlib.util
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

from knotenv.config import ConfigError
from knotenv.training.config import resolve
from knotenv.training.envs import make_vec_env
from tests.test_train import TINY as TRAIN_TINY

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
# the training tests' tiny run, without periodic or final evaluation (these tests time and compare rollouts)
# (lockstep here: these tests compare with DummyVecEnv; async rollouts in Ray actors have their own test below)
TINY = {**TRAIN_TINY, "eval.freq": 0, "final_eval.episodes": 0, "train.rollout": "lockstep"}


def _train_script():
    spec = importlib.util.spec_from_file_location("train_script_ray", ROOT / "train.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def kv(d: dict) -> list[str]:
    return [f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in d.items()]


def test_ray_vec_env_gives_the_dummy_trajectories(ray_local):
    """3 envs in 2 actors (2 + 1) vs one DummyVecEnv: 250 steps of seeded random actions, 50-step episodes."""
    cfg = resolve(CONFIGS / "ppo_residual_async.yaml", {**TINY, "train.vec_env": "ray", "train.ray_envs_per_actor": 2})
    dummy = make_vec_env(cfg, 3, "fast", 2, seed=11, vec_env="dummy")
    ray_env = make_vec_env(cfg, 3, "fast", 2, seed=11, vec_env="ray")
    try:
        assert ray_env.slices == [(0, 2), (2, 3)]
        rng = np.random.default_rng(0)
        o1, o2 = dummy.reset(), ray_env.reset()
        np.testing.assert_array_equal(o1, o2)
        assert o1.dtype == o2.dtype
        episodes = 0
        for _ in range(250):
            a = rng.uniform(-1, 1, size=(3, 12)).astype(np.float32)
            s1, s2 = dummy.step(a), ray_env.step(a)
            for x, y in zip(s1[:3], s2[:3], strict=True):
                np.testing.assert_array_equal(x, y)
                assert x.dtype == y.dtype
            for i1, i2 in zip(s1[3], s2[3], strict=True):
                assert set(i1) == set(i2)
                if "terminal_observation" in i1:
                    episodes += 1
                    np.testing.assert_array_equal(i1["terminal_observation"], i2["terminal_observation"])
                    assert i1["episode"]["r"] == i2["episode"]["r"]  # Monitor's episode record
        assert episodes >= 12  # 3 envs x 5 episodes of 50 steps
        # the attribute calls address envs by global index across actors
        assert ray_env.env_is_wrapped(__import__("stable_baselines3").common.monitor.Monitor) == [True] * 3
        assert ray_env.get_attr("spec", [1, 2])[0].id == "knotenv/SymmetricKnot-v0"
        lens = ray_env.env_method("get_episode_lengths", indices=[2, 0])
        assert lens == dummy.env_method("get_episode_lengths", indices=[2, 0])
        ray_env.set_attr("probe", 7, indices=[1, 2])
        assert ray_env.get_attr("probe", [1, 2]) == [7, 7]
    finally:
        dummy.close()
        ray_env.close()


def test_train_on_ray_learns_what_dummy_learns_and_resumes(ray_local, tmp_path):
    script = _train_script()
    runs = {}
    for vec in ("dummy", "ray"):
        runs[vec] = tmp_path / vec
        extra = {"train.vec_env": vec} | ({"train.ray_envs_per_actor": 1} if vec == "ray" else {})
        argv = [
            "--config",
            str(CONFIGS / "ppo_residual_async.yaml"),
            "--run-dir",
            str(runs[vec]),
            *kv({**TINY, **extra}),
        ]
        assert script.main(argv) == 0
    from stable_baselines3 import PPO

    a, b = (PPO.load(runs[v] / "model.zip", device="cpu") for v in ("dummy", "ray"))
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items(), strict=True):
        assert ka == kb
        assert torch.equal(va, vb), ka
    assert sorted(p.name for p in (runs["ray"] / "checkpoints").glob("*.zip")) == [
        "model_128_steps.zip",
        "model_64_steps.zip",
    ]
    # --resume on Ray, unchanged
    assert script.main(["--resume", str(runs["ray"]), "--total-timesteps", "192"]) == 0
    assert PPO.load(runs["ray"] / "model.zip", device="cpu").num_timesteps == 192
    info = json.loads((runs["ray"] / "run.json").read_text())
    assert [s["vec_env"] for s in info["segments"]] == ["ray", "ray"]
    # the trained zip (with vecnormalize.pkl and policy_meta.json) is shipped to the eval workers as bytes
    # and gives the serial harness's episodes
    from knotenv.distributed.ray_eval import run_policies
    from knotenv.eval.harness import evaluate_policy

    spec = str(runs["ray"] / "model.zip")
    kw = {"randomize": 2, "fidelity": "fast", "config": {"task.time_limit": 0.5}}
    serial = evaluate_policy(spec, "knotenv/SymmetricKnot-v0", 2, 5, progress=False, **kw)["per_episode"]
    tmp = Path(tempfile.gettempdir())
    before = set(tmp.glob("knotenv-policies-*"))
    dist, _ = run_policies([spec], "knotenv/SymmetricKnot-v0", 2, 5, workers=2, progress=False, **kw)
    strip = lambda recs: [{k: v for k, v in r.items() if k != "wall_time"} for r in recs]
    assert strip(dist[spec]["per_episode"]) == strip(serial)
    assert set(tmp.glob("knotenv-policies-*")) == before  # the workers removed the shipped models
    # train.py's final evaluation on Ray workers (final_eval.workers) gives the in-process one's episodes
    from knotenv.training.trainer import final_evaluation

    fe = {"final_eval.episodes": 2, "final_eval.transfer": False, "final_eval.baseline": "scripted-symmetric"}
    got = {}
    for w in (0, 2):
        cfg = resolve(runs["ray"] / "config.yaml", {**fe, "final_eval.workers": w})
        report = final_evaluation(cfg, runs["ray"])["eval"]
        got[w] = {k: strip(v["per_episode"]) for k, v in report["policies"].items()}
        assert ("--ray" in report["command"]) == (w > 0)
    assert got[0] == got[2] and len(got[0]) == 2


@pytest.mark.parametrize(
    "over,words",
    [
        ({"train.ray_address": "auto", "final_eval.workers": 0}, "only used with train.vec_env=ray"),
        ({"train.ray_envs_per_actor": 2}, "only used with train.vec_env=ray"),
        ({"final_eval.workers": -1}, "final_eval.workers"),
        ({"train.vec_env": "ray", "train.ray_address": "nohost"}, "train.ray_address"),
        ({"train.vec_env": "ray", "train.ray_envs_per_actor": 65}, "train.ray_envs_per_actor"),
        ({"train.vec_env": "rya"}, "train.vec_env"),
    ],
)
def test_bad_ray_training_config_is_refused(over, words):
    with pytest.raises(ConfigError, match=words):
        resolve(CONFIGS / "ppo_residual_async.yaml", {"train.rollout": "lockstep", **over})


def test_final_eval_workers_take_the_ray_address():
    cfg = resolve(CONFIGS / "ppo_residual_async.yaml", {"final_eval.workers": 2, "train.ray_address": "auto"})
    assert cfg.final_eval.workers == 2 and cfg.train.ray_address == "auto"


def test_bytes_per_step_are_the_obs_and_action_sizes():
    """The figures docs/explanation/scaling.md quotes: 88 float32 observations, 12 float32 actions, about 1 kB back."""
    from knotenv.bench.ray_scaling import bytes_per_step

    b = bytes_per_step()
    assert (b["obs_shape"], b["obs_dtype"], b["obs_raw_bytes"], b["action_raw_bytes"]) == ([88], "float32", 352, 48)
    assert b["action_raw_bytes"] < b["action_pickled_bytes"] < b["step_return_pickled_bytes_median"]
    assert b["obs_raw_bytes"] < b["step_return_pickled_bytes_median"] <= b["step_return_pickled_bytes_max"] < 4096


def test_more_actors_than_cluster_cpus_is_refused(ray_local):
    cfg = resolve(CONFIGS / "ppo_residual_async.yaml", {**TINY, "train.vec_env": "ray", "train.ray_envs_per_actor": 1})
    with pytest.raises(ValueError, match="3 envs at 1 per actor .* do not fit the cluster's 2 CPUs"):
        make_vec_env(cfg, 3, "fast", 0, seed=0, vec_env="ray")


def test_async_rollouts_in_ray_actors_match_subproc_workers(ray_local):
    """vec_env=ray with rollout=async: each actor plays its sub-env's column, exactly as a SubprocVecEnv worker."""
    from tests.test_async_rollout import one_rollout

    ray = {"train.vec_env": "ray", "train.ray_envs_per_actor": 1}
    ray_cols = one_rollout("async", ray, n_steps=60, quiet=False)
    sub_cols = one_rollout("async", n_steps=60, quiet=False)
    assert np.abs(ray_cols["actions"]).max() > 0  # exploring: the columns carry each sub-env's own noise stream
    for k, v in sub_cols.items():
        np.testing.assert_array_equal(ray_cols[k], v, err_msg=k)
