"""Scripted demonstrations as Minari datasets: written, read back by minari.load_dataset, cloned from."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.datasets import KNOT_CLASSES, collect_dataset, demos_from_dataset
from knotenv.datasets.__main__ import main as datasets_main
from knotenv.learning import dart

minari = pytest.importorskip("minari")
SHORT = {"task.time_limit": 0.5}  # 50-step episodes


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("minari")
    mp = pytest.MonkeyPatch()
    mp.setenv("MINARI_DATASETS_PATH", str(path))
    yield path
    mp.undo()


@pytest.fixture(scope="module")
def noisy(store):
    return collect_dataset(episodes=2, randomize=1, sigma=0.05, seed=321, config=SHORT, ref_episodes=1, verbose=False)


def test_dataset_holds_the_episodes_with_their_infos(noisy):
    ds = minari.load_dataset("knotenv/symmetric/L1-noise050-v0")
    assert ds.total_episodes == 2 and ds.total_steps == noisy.total_steps
    env = gym.make("knotenv/SymmetricKnot-v0", randomize=1, fidelity="fast", config=SHORT)
    for ep, seed in zip(ds.iterate_episodes(), (321, 322), strict=True):
        n = len(ep.actions)
        assert ep.observations.shape == (n + 1, *env.observation_space.shape)
        assert ep.rewards.shape == ep.terminations.shape == (n,)
        assert ep.terminations[-1] or ep.truncations[-1]
        assert not ep.terminations[:-1].any()
        info = ep.infos
        assert set(info) == {"state", "seed", "stage", "knot_class", "is_success", "executed_action"}
        assert (info["seed"] == seed).all()
        assert info["state"].shape[0] == n + 1 and info["state"].dtype == np.float64
        assert np.all(np.diff(info["stage"]) >= 0)  # the highest stage reached never goes down
        assert set(info["knot_class"]) <= set(range(len(KNOT_CLASSES)))
        noise = info["executed_action"][1:] - ep.actions
        assert 0.02 < noise[np.abs(ep.actions) < 0.8].std() < 0.08  # the env ran the noisy action
        # the state of the first step is the seeded reset's, and the observation matches it
        obs0, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(ep.observations[0], obs0)
        np.testing.assert_array_equal(info["state"][0], env.unwrapped.sim.get_state()["x"])


def test_dataset_labels_are_the_dart_demos(noisy):
    """The dataset's (observation, action) pairs are exactly the in-memory DART demos of the same seeds."""
    mem = dart.collect(2, 0.05, seed=321, randomize=1, fidelity="fast", config=SHORT)
    d = demos_from_dataset(noisy)
    np.testing.assert_array_equal(d.obs, mem.obs)
    np.testing.assert_array_equal(d.actions, mem.actions)
    assert list(d.seeds) == [321, 322]


def test_reference_scores_normalize_returns(noisy):
    meta = noisy.storage.metadata
    lo, hi = meta["ref_min_score"], meta["ref_max_score"]
    assert hi > lo  # the script beats random
    np.testing.assert_allclose(minari.get_normalized_score(noisy, np.array([lo, hi])), [0.0, 1.0])


def test_bad_arguments_are_refused_before_anything_runs(store, capsys):
    assert datasets_main(["collect", "--episodes", "1", "--noise", "-1"]) == 2
    assert "sigma" in capsys.readouterr().err
    assert datasets_main(["collect", "--knot", "bowline", "--episodes", "1"]) == 2
    assert "bowline" in capsys.readouterr().err
    assert not list(store.rglob("*bowline*"))


def test_clone_from_the_dataset_cli(noisy, tmp_path):
    out = tmp_path / "bc"
    assert (
        datasets_main(["clone", "--dataset", "knotenv/symmetric/L1-noise050-v0", "--out", str(out), "--epochs", "2"])
        == 0
    )
    from knotenv.policies.loading import load_policy

    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=SHORT)
    pol = load_policy(str(out / "model.zip"), env)
    obs, _ = env.reset(seed=1)
    action, _ = pol.predict(obs)
    assert action.shape == (12,) and np.all(np.abs(action) <= 1)
