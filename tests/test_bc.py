"""Behaviour cloning: DART demos (noisy execution, clean labels) and the torch loop into an SB3 PPO policy."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.learning import bc, dart

SHORT = {"task.time_limit": 0.5}  # 50-step episodes


@pytest.fixture(scope="module")
def demos():
    return dart.collect(2, 0.05, seed=123, randomize=1, fidelity="fast", config=SHORT)


def test_dart_executes_noise_but_labels_the_scripts_action():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=SHORT)
    from knotenv.eval.episode import run_episode
    from knotenv.policies.loading import load_policy

    noisy = dart.NoisyExpert(load_policy("scripted-symmetric", env), 0.05)
    run_episode(env, noisy, 5)
    labels, executed = np.stack(noisy.labels), np.stack(noisy.executed)
    assert labels.shape == executed.shape == (len(noisy.obs), 12)
    assert np.all(np.abs(executed) <= 1.0)
    diff = (executed - labels)[np.abs(labels) < 0.8]  # entries where no clip hides the noise
    assert 0.03 < diff.std() < 0.07  # the executed action carries sigma 0.05 of noise
    # each label is the script's action for the observation the noisy episode reached
    script = load_policy("scripted-symmetric", env)
    again = dart.NoisyExpert(script, 0.05)
    run_episode(env, again, 5)
    np.testing.assert_array_equal(np.stack(again.labels), labels)  # same seed, same noise, same demo
    clean = dart.NoisyExpert(load_policy("scripted-symmetric", env), 0.0)
    run_episode(env, clean, 5)
    np.testing.assert_array_equal(np.stack(clean.labels), np.stack(clean.executed))
    assert not np.array_equal(np.stack(clean.obs), np.stack(noisy.obs))  # the noise moved the states


def test_demos_do_not_depend_on_the_number_of_workers(demos):
    two = dart.collect(2, 0.05, seed=123, randomize=1, fidelity="fast", config=SHORT, workers=2)
    np.testing.assert_array_equal(two.obs, demos.obs)
    np.testing.assert_array_equal(two.actions, demos.actions)
    assert list(demos.seeds) == [123, 124] and demos.episode_lengths.sum() == len(demos.obs)
    first = demos.first(1)
    assert first.episodes == 1 and len(first.obs) == demos.episode_lengths[0]


@pytest.mark.parametrize(
    "kwargs, words",
    [({"sigma": -0.1}, "sigma"), ({"sigma": float("nan")}, "sigma"), ({"workers": 0}, "workers")],
)
def test_bad_collection_settings_are_refused(kwargs, words):
    with pytest.raises(ValueError, match=words):
        dart.collect(1, **{"sigma": 0.02, **kwargs})


def test_clone_fits_the_labels_and_loads_in_the_harness(demos, tmp_path):
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=SHORT)
    cfg = bc.BCConfig(epochs=150, net_arch=(64, 64), batch_size=64)
    model, vn, info = bc.clone(demos, env.observation_space, env.action_space, cfg)
    assert info["losses"][-1] < 0.2 * info["losses"][0]  # the loop learns
    x = vn.normalize_obs(demos.obs).astype(np.float32)
    pred, _ = model.predict(x, deterministic=True)
    assert np.mean((pred - demos.actions) ** 2) < info["losses"][0]
    np.testing.assert_allclose(vn.obs_rms.mean, demos.obs.astype(np.float64).mean(axis=0), rtol=1e-9)
    assert float(np.exp(model.policy.log_std.detach().numpy()).mean()) == pytest.approx(0.02, rel=1e-4)
    path = bc.save(model, vn, tmp_path / "bc", {"demos": demos.summary()})
    assert json.loads((tmp_path / "bc" / "policy_meta.json").read_text())["residual"] is None
    from knotenv.policies.loading import load_policy

    pol = load_policy(str(path), env)  # an SB3 zip with its statistics beside it, like any trained model
    for o, want in zip(demos.obs[:5], pred[:5], strict=True):
        np.testing.assert_allclose(pol.predict(o)[0], want, atol=1e-6)


def test_clone_refuses_demos_that_do_not_fit_the_spaces(demos):
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=SHORT)
    short = dart.Demos(demos.obs[:, :10], demos.actions, demos.episode_lengths, demos.successes, demos.seeds)
    with pytest.raises(ValueError, match="do not fit"):
        bc.clone(short, env.observation_space, env.action_space, bc.BCConfig(epochs=1))
    with pytest.raises(ValueError, match="epochs"):
        bc.clone(demos, env.observation_space, env.action_space, bc.BCConfig(epochs=0))
