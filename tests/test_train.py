"""train.py end to end on tiny budgets: run folder, reload, resume, seeding, config refusal."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import knotenv  # noqa: F401
from knotenv.config import ConfigError, make_config
from knotenv.training.config import TrainConfig, resolve

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

# a few hundred steps: tiny rollouts and nets, fast fidelity, 0.5 s episodes (50 steps), 1 eval episode
TINY = {
    "train.total_timesteps": 128,
    "train.fidelity": "fast",  # the main job trains at standard fidelity; tests take the cheaper physics
    "eval.fidelity": "fast",
    "train.n_envs": 2,
    "train.progress_bar": False,
    "train.verbose": 0,
    "ppo.n_steps": 32,
    "ppo.batch_size": 32,
    "ppo.n_epochs": 2,
    "ppo.net_arch": [16, 16],
    "sac.learning_starts": 32,
    "sac.batch_size": 16,
    "sac.buffer_size": 1000,
    "sac.net_arch": [16, 16],
    "eval.freq": 64,
    "eval.episodes": 1,
    "checkpoint.freq": 64,
    "final_eval.episodes": 1,
    "final_eval.fidelity": "fast",
    "final_eval.workers": 0,  # in this process (the main job's 2 Ray workers cannot record --rerun)
    "env.task.time_limit": 0.5,
}
# the main job (configs/default.yaml) clones DART demos first: two 50-step demos, a few epochs, in this process
TINY_BC = {**TINY, "bc.demos": 2, "bc.workers": 1, "bc.epochs": 3, "bc.batch_size": 32, "ppo.value_warmup_rollouts": 1}


def _load_train_script():
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


train_script = _load_train_script()


def kv(d: dict) -> list[str]:
    return [f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in d.items()]


def probe_obs(n: int = 3) -> np.ndarray:
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config={"task.time_limit": 0.5})
    obs, _ = env.reset(seed=7)
    out = [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(env.action_space.sample() * 0)
        out.append(obs)
    return np.stack(out), env


# ---------------------------------------------------------------------------------------- config checks
@pytest.mark.parametrize(
    "name",
    [
        "default",
        "ppo_residual_async",
        "ppo_residual",
        "sac_residual",
        "ppo_full",
        "ppo_full_delta",
        "sac_full_delta",
        "fast",
    ],
)
def test_shipped_configs_resolve(name):
    cfg = resolve(CONFIGS / f"{name}.yaml")
    assert isinstance(cfg, TrainConfig)


def test_fast_yaml_is_the_fast_fidelity():
    assert make_config(str(CONFIGS / "fast.yaml"), fidelity="standard") == make_config(None, fidelity="fast")
    assert make_config(str(CONFIGS / "fast.yaml"), fidelity="standard") != make_config(None, fidelity="standard")


@pytest.mark.parametrize(
    "override, words",
    [
        ("ppo.n_stepz=64", ["ppo.n_stepz", "n_steps"]),
        ("bogus=1", ["bogus"]),
        ("ppo.n_steps=1", ["ppo.n_steps", "[2,"]),
        ("train.algo=a2c", ["train.algo", "ppo", "sac"]),
        ("env.task.time_limit=0.01", ["task.time_limit", "0.5"]),
        ("env.task.time_limt=1.0", ["time_limt", "time_limit"]),
        ("residual.scale=-1", ["residual.scale", "[0.0, 1.0]"]),
        ("ppo.batch_size=100000", ["ppo.batch_size", "n_steps"]),
        ("ppo.net_arch=[0]", ["ppo.net_arch"]),
        ("bc.sigma=2", ["bc.sigma", "[0.0, 1.0]"]),
        ("train.mode=residual", ["bc.demos", "train.mode=full"]),
        ("normalize.reward=true", ["bc.demos", "normalize.reward=false"]),
        ("ppo.activation=gelu", ["ppo.activation", "relu"]),
    ],
)
def test_bad_config_refused_before_training(tmp_path, capsys, override, words):
    run = tmp_path / "run"
    rc = train_script.main(["--config", str(CONFIGS / "default.yaml"), "--run-dir", str(run), override])
    assert rc == 2
    err = capsys.readouterr().err
    assert "config error" in err
    for w in words:
        assert w in err
    assert not run.exists()  # nothing was started


def test_rerun_recording_with_ray_final_eval_workers_is_refused_before_training(tmp_path, capsys):
    run = tmp_path / "run"
    argv = ["--config", str(CONFIGS / "default.yaml"), "--run-dir", str(run), "--rerun", str(tmp_path / "f.rrd")]
    assert train_script.main([*argv, "final_eval.workers=2"]) == 2
    assert "final_eval.workers=0" in capsys.readouterr().err
    assert not run.exists()


def test_final_eval_on_ray_without_ray_installed_is_refused_before_training(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    run = tmp_path / "run"
    argv = ["--config", str(CONFIGS / "default.yaml"), "--run-dir", str(run), "final_eval.workers=2"]
    assert train_script.main(argv) == 2
    assert ".[ray]" in capsys.readouterr().err
    assert not run.exists()


def test_bad_yaml_key_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  algo: ppo\n  totl_timesteps: 10\n")
    with pytest.raises(ConfigError, match="totl_timesteps"):
        resolve(bad)


def test_resume_refuses_config_changes(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    rc = train_script.main(["--resume", str(run), "ppo.n_steps=64"])
    assert rc == 2 and "ppo.n_steps" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """One CLI run of the main job (clone 2 DART demos, then 128 steps of PPO): periodic eval, checkpoints, the
    best evaluation's policy kept, a 1-episode final eval of the policy, the clone and the script recorded."""
    base = tmp_path_factory.mktemp("train")
    run = base / "run"
    rrd = base / "rec" / "final.rrd"  # a folder that does not exist yet
    argv = ["--config", str(CONFIGS / "default.yaml"), "--run-dir", str(run), "--rerun", str(rrd), *kv(TINY_BC)]
    rc = train_script.main(argv)
    assert rc == 0
    return run


def test_run_folder_contents(trained_run):
    run = trained_run
    for name in (
        "config.yaml",
        "model.zip",
        "vecnormalize.pkl",
        "policy_meta.json",
        "eval.json",
        "learning_curve.png",
        "run.json",
        "eval/evaluations.npz",
        "bc/model.zip",
        "bc/vecnormalize.pkl",
        "bc/policy_meta.json",
        "bc/bc.json",
        "best/model.zip",
        "best/best.json",
        "last/model.zip",
    ):
        assert (run / name).is_file(), name
    assert not list(run.rglob(".*.tmp*"))  # no temporary files left behind
    assert (run / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list((run / "tb").rglob("events.out.tfevents*"))
    # the CPU split: the learner process, and the SubprocVecEnv workers when the config uses them
    seg = json.loads((run / "run.json").read_text())["segments"][-1]
    assert seg["cpu_s_learner"] > 0
    assert (seg["cpu_s_envs"] is None) == (seg["vec_env"] != "subproc")
    assert seg["cpu_s_envs"] is None or seg["cpu_s_envs"] > 0
    # every checkpoint has its VecNormalize stats next to it
    zips = sorted((run / "checkpoints").glob("model_*_steps.zip"))
    assert [z.name for z in zips] == ["model_128_steps.zip", "model_64_steps.zip"]
    for z in zips:
        steps = z.name.split("_")[1]
        assert (run / "checkpoints" / f"model_{steps}_steps_vecnormalize.pkl").is_file()
    assert (run / "checkpoints" / "policy_meta.json").is_file()
    # config.yaml: every field of every section, plus the resolved env config
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    for sec in dataclasses.fields(TrainConfig):
        if sec.name != "env":
            assert set(cfg[sec.name]) == {f.name for f in dataclasses.fields(sec.default_factory())}
    assert cfg["env"] == {"task": {"time_limit": 0.5}}
    assert cfg["env_resolved"]["fast"]["task"]["time_limit"] == 0.5
    assert cfg["train"]["total_timesteps"] == 128
    meta = json.loads((run / "policy_meta.json").read_text())
    assert meta["residual"] is None and meta["mode"] == "full"  # no script at run time
    best = json.loads((run / "best" / "best.json").read_text())
    assert meta["kept"] == "best" and meta["num_timesteps"] == best["timesteps"]
    fit = json.loads((run / "bc" / "bc.json").read_text())
    assert fit["demos"]["episodes"] == 2 and fit["demos"]["sigma"] == 0.02 and len(fit["fit"]["losses"]) == 3
    report = json.loads((run / "eval.json").read_text())
    assert list(report["policies"]) == [str(run / "model.zip"), str(run / "bc" / "model.zip"), "scripted-symmetric"]
    for fig in report["policies"].values():
        assert fig["episodes"] == 1 and "success_rate" in fig
    recorded = sorted(p.name for p in (run.parent / "rec").glob("*.rrd"))
    assert len(recorded) == 3 and "final_scripted-symmetric.rrd" in recorded  # one per policy of the final eval
    with np.load(run / "eval" / "evaluations.npz") as d:
        assert list(d["timesteps"]) == [0, 64, 128]  # the untrained policy first
        assert d["successes"].shape == (3, 1)


def test_reloaded_model_acts_the_same(trained_run):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from knotenv.policies.loading import load_policy

    run = trained_run
    obs, env = probe_obs()
    a = PPO.load(run / "model.zip", device="cpu")
    b = PPO.load(run / "best" / "model.zip", device="cpu")
    last = PPO.load(run / "last" / "model.zip", device="cpu")
    ck = PPO.load(run / "checkpoints" / "model_128_steps.zip", device="cpu")
    vn = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([lambda: env]))
    clone_vn = VecNormalize.load(str(run / "bc" / "vecnormalize.pkl"), DummyVecEnv([lambda: env]))
    np.testing.assert_array_equal(vn.obs_rms.mean, clone_vn.obs_rms.mean)  # the demos' statistics, kept frozen
    x = vn.normalize_obs(obs)
    act_a, _ = a.predict(x, deterministic=True)
    np.testing.assert_array_equal(act_a, b.predict(x, deterministic=True)[0])
    np.testing.assert_array_equal(last.predict(x, deterministic=True)[0], ck.predict(x, deterministic=True)[0])
    assert last.num_timesteps == 128
    # the harness loader: the model on the normalized observation, no base policy
    pol = load_policy(str(run / "model.zip"), env)
    for o, want in zip(obs, act_a, strict=True):
        np.testing.assert_allclose(pol.predict(o, deterministic=True)[0], want, atol=1e-6)
    # a checkpoint loads the same way (its stats and policy_meta.json sit next to it)
    ckp = load_policy(str(run / "checkpoints" / "model_128_steps.zip"), env)
    for o in obs:
        np.testing.assert_allclose(
            ckp.predict(o)[0], last.predict(vn.normalize_obs(o), deterministic=True)[0], atol=1e-6
        )


def test_the_fine_tune_starts_from_the_clone_and_warms_its_critic_up_first(tmp_path):
    """The fine-tune starts as the clone; the first rollout's update moves only the critic, the next the actor.

    (A checkpoint at 64 or 128 steps is taken after that rollout is collected and before its update; the run
    goes on to 192 so that the end-of-run checkpoint does not overwrite the one at 128.)"""
    from stable_baselines3 import PPO

    from knotenv.training.trainer import train_model

    over = {**TINY_BC, "eval.freq": 0, "checkpoint.freq": 64, "train.total_timesteps": 192}
    run = tmp_path / "run"
    train_model(resolve(CONFIGS / "default.yaml", over), run)

    def weights(path):
        return {k: v.numpy() for k, v in PPO.load(path, device="cpu").policy.state_dict().items()}

    clone = weights(run / "bc" / "model.zip")
    start = weights(run / "checkpoints" / "model_64_steps.zip")
    warm = weights(run / "checkpoints" / "model_128_steps.zip")
    end = weights(run / "model.zip")
    actor = [k for k in clone if k.startswith(("mlp_extractor.policy_net", "action_net", "log_std"))]
    critic = [k for k in clone if k.startswith(("mlp_extractor.value_net", "value_net"))]
    for k in actor:
        np.testing.assert_array_equal(start[k], clone[k])  # the clone's actor, copied
        np.testing.assert_array_equal(warm[k], clone[k])  # the warm-up update left it alone
    assert any(not np.array_equal(warm[k], start[k]) for k in critic)  # ... and trained the critic
    assert any(not np.array_equal(end[k], clone[k]) for k in actor)  # then the actor trains


def test_residual_model_loads_as_base_plus_scaled_correction(tmp_path):
    """A residual run's model.zip loads in the harness as clip(base + scale * model(normalized obs))."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from knotenv.policies.loading import load_policy

    model = _train(tmp_path, "ppo_residual.yaml")
    run = next(tmp_path.iterdir())
    obs, env = probe_obs()
    meta = json.loads((run / "policy_meta.json").read_text())
    scale = meta["residual"]["scale"]
    assert meta["residual"]["base"] == "scripted-symmetric" and scale > 0
    vn = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([lambda: env]))
    act, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    pol = load_policy(str(run / "model.zip"), env)
    base = load_policy("scripted-symmetric", env)
    for o, ar in zip(obs, act, strict=True):
        want = np.clip(base.predict(o)[0] + scale * np.clip(ar, -1, 1), -1, 1)
        np.testing.assert_allclose(pol.predict(o, deterministic=True)[0], want, atol=1e-6)


def test_resume_continues_the_timestep_count(trained_run):
    from stable_baselines3 import PPO

    run = trained_run
    before = json.loads((run / "run.json").read_text())
    rc = train_script.main(["--resume", str(run), "--total-timesteps", "256", "final_eval.episodes=0"])
    assert rc == 0
    model = PPO.load(run / "last" / "model.zip", device="cpu")  # model.zip: the best evaluation's policy
    assert model.num_timesteps == 256
    assert (run / "checkpoints" / "model_256_steps.zip").is_file()
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["train"]["total_timesteps"] == 128  # the run's config is kept; only the budget was extended
    info = json.loads((run / "run.json").read_text())
    assert len(info["segments"]) == len(before["segments"]) + 1
    assert info["segments"][-1]["started_at_steps"] == 128
    with np.load(run / "eval" / "evaluations.npz") as d:  # the learning curve keeps the first segment
        assert list(d["timesteps"]) == [0, 64, 128, 192, 256]


# ---------------------------------------------------------------------------------------- seeding, algorithms
def _train(tmp_path, name, **over):
    from knotenv.training.trainer import train_model

    cfg = resolve(CONFIGS / name, {**TINY, "eval.freq": 0, "checkpoint.freq": 0, "train.total_timesteps": 64, **over})
    model, _ = train_model(cfg, tmp_path / f"{name}-{over.get('train.seed', 0)}-{len(list(tmp_path.iterdir()))}")
    return model


def test_training_is_seeded(tmp_path):
    obs, _ = probe_obs()
    tiny = {k: v for k, v in TINY_BC.items() if k.startswith("bc.")}
    a = _train(tmp_path, "default.yaml", **{**tiny, "train.seed": 3})
    b = _train(tmp_path, "default.yaml", **{**tiny, "train.seed": 3})
    c = _train(tmp_path, "default.yaml", **{**tiny, "train.seed": 4})
    pa, pb, pc = (m.predict(obs, deterministic=True)[0] for m in (a, b, c))
    np.testing.assert_array_equal(pa, pb)
    assert not np.array_equal(pa, pc)


@pytest.mark.parametrize("name", ["sac_residual.yaml", "ppo_full.yaml", "sac_full_delta.yaml"])
def test_other_algorithms_train_and_save(tmp_path, name):
    from stable_baselines3 import PPO, SAC

    model = _train(tmp_path, name)
    assert model.num_timesteps == 64
    run = next(tmp_path.iterdir())
    cls = SAC if name.startswith("sac") else PPO
    assert isinstance(model, cls)
    assert cls.load(run / "model.zip", device="cpu").num_timesteps == 64
    meta = json.loads((run / "policy_meta.json").read_text())
    assert (meta["residual"] is None) == ("full" in name)


def test_subproc_vec_env_gives_the_dummy_trajectories():
    """configs/default.yaml steps its envs in subprocesses: the same seeded envs as DummyVecEnv, step for step."""
    from knotenv.training.envs import make_vec_env

    cfg = resolve(CONFIGS / "default.yaml", {"env.task.time_limit": 0.5})
    assert cfg.train.vec_env == "subproc"
    dummy = make_vec_env(cfg, 2, "fast", 1, seed=3, vec_env="dummy")
    sub = make_vec_env(cfg, 2, "fast", 1, seed=3, vec_env="subproc")
    try:
        np.testing.assert_array_equal(dummy.reset(), sub.reset())
        rng = np.random.default_rng(0)
        for _ in range(60):  # 50-step episodes: the auto-reset is covered too
            a = rng.uniform(-0.2, 0.2, size=(2, 12)).astype(np.float32)
            (o1, r1, d1, _), (o2, r2, d2, _) = dummy.step(a), sub.step(a)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(d1, d2)
            # DummyVecEnv keeps rewards in float32, SubprocVecEnv stacks the envs' floats as float64
            np.testing.assert_array_equal(r1.astype(np.float32), r2.astype(np.float32))
    finally:
        dummy.close()
        sub.close()


def test_periodic_evaluation_shares_its_episodes_over_eval_n_envs(tmp_path, monkeypatch):
    """eval.n_envs=2: the periodic evaluation runs in two subprocesses, each playing its episodes alone
    (callbacks.evaluate_in_workers), and still records every episode."""
    import knotenv.training.trainer as trainer

    made = []
    real = trainer.make_vec_env

    def spy(cfg, n_envs, fidelity, randomize, seed, vec_env="dummy", collector=False):
        made.append((n_envs, vec_env))
        return real(cfg, n_envs, fidelity, randomize, seed, vec_env, collector)

    monkeypatch.setattr(trainer, "make_vec_env", spy)
    import knotenv.training.callbacks as callbacks

    played = []
    real_eval = callbacks.evaluate_in_workers

    def eval_spy(model, env, n_eval_episodes, **kw):
        played.append(n_eval_episodes)
        return real_eval(model, env, n_eval_episodes, **kw)

    monkeypatch.setattr(callbacks, "evaluate_in_workers", eval_spy)
    over = {**TINY_BC, "eval.episodes": 3, "eval.n_envs": 2, "checkpoint.freq": 0, "train.total_timesteps": 64}
    trainer.train_model(resolve(CONFIGS / "default.yaml", over), tmp_path / "run")
    assert made[1] == (2, "subproc")
    assert played == [3, 3]  # both evaluations (at 0 and 64 steps) played in the eval workers
    with np.load(tmp_path / "run" / "eval" / "evaluations.npz") as d:
        assert list(d["timesteps"]) == [0, 64] and d["successes"].shape == (2, 3)


def test_residual_scale_is_annealed_from_scale_start(tmp_path):
    """residual.scale_start=0: the sub-envs' scale moves linearly to residual.scale over residual.anneal_steps,
    and policy_meta.json records the scale the policy was last trained with (the harness rebuilds it so)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from knotenv.envs.wrappers import ResidualAction
    from knotenv.policies.loading import load_policy
    from knotenv.training.callbacks import ResidualScaleSchedule

    sched = ResidualScaleSchedule(0.0, 0.1, 100)
    assert [sched.scale_at(t) for t in (0, 50, 100, 200)] == pytest.approx([0.0, 0.05, 0.1, 0.1])
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config={"task.time_limit": 0.5})
    venv = DummyVecEnv([lambda: ResidualAction(env, load_policy("scripted-symmetric", env), 0.2)])
    venv.env_method("set_scale", 0.03)
    assert venv.get_attr("scale") == [0.03]
    with pytest.raises(ValueError, match="scale"):
        venv.env_method("set_scale", float("nan"))
    over = {"residual.scale_start": 0.0, "residual.scale": 0.1, "residual.anneal_steps": 128}
    _train(tmp_path, "ppo_residual.yaml", **over)  # 64 steps: half way
    run = next(tmp_path.iterdir())
    assert json.loads((run / "policy_meta.json").read_text())["residual"]["scale"] == pytest.approx(0.05)


def test_results_record_of_a_run(trained_run, tmp_path):
    from knotenv.training.results import write_record

    out = write_record(trained_run, tmp_path / "rec.json")
    rec = json.loads(out.read_text())
    assert set(rec["policies"]) == {"fine-tuned (model.zip)", "clone (bc/model.zip)", "scripted-symmetric"}
    for fig in rec["policies"].values():
        assert fig["episodes"] == 1 and len(fig["ci95"]) == 2
    assert rec["demos"]["episodes"] == 2 and rec["kept"]["timesteps"] in (0, 64, 128)
    assert rec["machine"]["git"]["commit"] and rec["command"].startswith("python train.py")
