"""Residual PPO on the Persian knot (configs/ppo_residual_persian.yaml): the training stack on the asymmetric env."""

import json
from pathlib import Path

import numpy as np

from knotenv.eval.episode import make_env
from knotenv.policies.loading import load_policy
from knotenv.policies.scripted import AsymmetricKnotPolicy
from knotenv.training.config import resolve
from knotenv.training.trainer import train_model
from tests.test_train import TINY as TRAIN_TINY

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "ppo_residual_persian.yaml"
# the training tests' tiny run, with the residual's full scale reached inside it and no evaluations
TINY = {**TRAIN_TINY, "train.total_timesteps": 64, "residual.anneal_steps": 64, "eval.freq": 0}
TINY.update({"checkpoint.freq": 0, "final_eval.episodes": 0})


def test_the_persian_residual_config_corrects_the_scripted_persian_knot_from_a_zero_scale():
    cfg = resolve(CONFIG)
    assert cfg.train.env_id == "knotenv/AsymmetricKnot-v0"
    assert cfg.residual.base == "scripted-asymmetric"
    assert cfg.final_eval.baseline == "scripted-asymmetric"
    assert cfg.residual.scale_start == 0.0 and 0.0 < cfg.residual.scale <= 0.05
    assert 0 < cfg.residual.anneal_steps <= cfg.train.total_timesteps


def test_a_residual_trained_on_the_persian_knot_plays_it_on_top_of_the_persian_script(tmp_path):
    run = tmp_path / "run"
    model, _ = train_model(resolve(CONFIG, TINY), run)
    assert model.num_timesteps >= 64
    meta = json.loads((run / "policy_meta.json").read_text())
    assert meta["env_id"] == "knotenv/AsymmetricKnot-v0"
    assert meta["residual"] == {"base": "scripted-asymmetric", "scale": 0.05}  # annealed to its full scale
    env = make_env("knotenv/AsymmetricKnot-v0", randomize=1, fidelity="fast", config={"task.time_limit": 0.5})
    try:
        pol = load_policy(str(run / "model.zip"), env, 0)
        assert isinstance(pol.base, AsymmetricKnotPolicy)
        obs, _ = env.reset(seed=3)
        pol.reset()
        for _ in range(5):
            action, _ = pol.predict(obs, deterministic=True)
            base, _ = pol.base.predict(obs, deterministic=True)
            # within the residual's scale of the script's action, never further
            assert np.all(np.abs(action - np.clip(base, -1, 1)) <= 0.05 + 1e-6)
            obs, *_ = env.step(action)
    finally:
        env.close()
