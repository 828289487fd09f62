"""Observation windows (knotenv.policies.history) and the level-3 student's training data (learning.distill)."""

from __future__ import annotations

import numpy as np
import pytest

from knotenv.envs.disturb import KEYPOINT_FIELDS
from knotenv.learning.dart import Demos
from knotenv.learning.distill import noisy_history_demos
from knotenv.policies.history import ObservationHistory, check_history, stack_episodes


def test_training_windows_are_the_run_time_windows():
    rng = np.random.default_rng(0)
    lengths = [3, 5, 1]
    obs = rng.normal(size=(sum(lengths), 2)).astype(np.float32)
    stacked = stack_episodes(obs, lengths, 3)
    h, i = ObservationHistory(3), 0
    for n in lengths:
        for t in range(n):
            assert np.array_equal(h(obs[i], start=t == 0), stacked[i])
            i += 1
    assert np.array_equal(stacked[0], np.tile(obs[0], 3))  # an episode starts with its first observation repeated
    assert np.array_equal(stacked[3][-2:], obs[3]) and np.array_equal(stacked[3][:2], obs[3])  # no leak across


@pytest.mark.parametrize("k", [0, 65, 2.0, True, "4"])
def test_bad_history_is_refused(k):
    with pytest.raises(ValueError, match="obs_history"):
        check_history(k)


def test_bad_episode_lengths_are_refused():
    with pytest.raises(ValueError, match="do not split"):
        stack_episodes(np.zeros((4, 2)), [2, 1], 2)


def _layout():
    return {"yarn_keypoints": slice(0, 3), "warp_left": slice(3, 4), "warp_right": slice(4, 5), "other": slice(5, 7)}


def test_student_data_redraws_the_noise_on_the_keypoints_only():
    clean = np.arange(14, dtype=np.float32).reshape(2, 7)
    d = Demos(clean + 0, np.ones((2, 3), np.float32), np.array([2]), np.array([True]), np.array([5]), clean_obs=clean)
    out = noisy_history_demos(d, _layout(), 0.7, history=1, passes=3, seed=0)
    assert out.obs.shape == (6, 7) and out.actions.shape == (6, 3) and out.episodes == 3
    keys = np.r_[0:5]
    assert np.array_equal(out.obs[:, 5:], np.tile(clean[:, 5:], (3, 1)))  # what the tracker does not see is exact
    noise = out.obs[:, keys] - np.tile(clean[:, keys], (3, 1))
    assert np.all(noise != 0.0) and not np.array_equal(noise[:2], noise[2:4])  # a fresh draw per pass
    assert set(KEYPOINT_FIELDS) <= set(_layout())
    again = noisy_history_demos(d, _layout(), 0.7, history=1, passes=3, seed=0)
    assert np.array_equal(out.obs, again.obs)  # same seed, same noise
    assert noisy_history_demos(d, _layout(), 0.7, history=2, passes=1).obs.shape == (2, 14)


def test_student_data_needs_the_teachers_observations():
    d = Demos(
        np.zeros((2, 7), np.float32), np.zeros((2, 3), np.float32), np.array([2]), np.array([True]), np.array([0])
    )
    with pytest.raises(ValueError, match="clean observations"):
        noisy_history_demos(d, _layout(), 0.7, history=4, passes=2)


def test_dagger_labels_the_students_states_with_the_teachers_actions():
    import gymnasium as gym

    from knotenv.learning.distill import concat, dagger_demos
    from knotenv.policies.loading import load_policy

    cfg = {"task.time_limit": 0.5}
    kw = {"env_id": "knotenv/SymmetricKnot-v0", "expert": "scripted-symmetric", "randomize": 3, "fidelity": "fast"}
    d = dagger_demos("random", 2, 70_000, config=cfg, **kw)
    assert d.episodes == 2 and len(d.obs) == d.episode_lengths.sum() == len(d.actions)
    assert np.array_equal(d.obs, d.clean_obs) and np.all(np.abs(d.actions) <= 1.0)
    env = gym.make(kw["env_id"], randomize=3, fidelity="fast", config=cfg)
    env.reset(seed=70_000)
    script = load_policy("scripted-symmetric", env)
    script.reset()
    first, _ = script.predict(env.unwrapped.clean_obs, episode_start=np.array([True]))
    assert np.allclose(d.actions[0], np.clip(first, -1, 1))  # the teacher's action from the true first state
    assert np.array_equal(d.clean_obs[0], env.unwrapped.clean_obs)
    both = concat([d, d])
    assert both.episodes == 4 and np.array_equal(both.clean_obs[len(d.obs) :], d.clean_obs)


def test_wrappers_pass_episode_hooks_on_to_the_policies_that_have_them():
    from knotenv.policies.base import episode_starts, forward

    calls = []

    class Seeded:
        def seed_episode(self, s):
            calls.append(s)

    forward((Seeded(), None, object(), Seeded()), "seed_episode", 7)
    assert calls == [7, 7]
    assert episode_starts(np.array([True])) and not episode_starts(np.array([False])) and not episode_starts(None)
