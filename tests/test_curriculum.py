"""The reverse curriculum: starts move back along each demonstration when, and only when, they succeed."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from knotenv.config import ConfigError
from knotenv.config.episode import CurriculumConfig
from knotenv.envs.curriculum import ReverseCurriculum


class FakeDemoEnv(gym.Env):
    """One step per episode; succeeds when started at least ``easy_from`` steps into the demonstration."""

    observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def __init__(self, easy_from: int = 0):
        self.easy_from = easy_from
        self.starts: list[tuple[int, int]] = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        assert options["start"] == "demo"
        self.starts.append((options["demo"], options["step"]))
        return np.zeros(1, np.float32), {}

    def step(self, action):
        ok = self.starts[-1][1] >= self.easy_from
        return np.zeros(1, np.float32), float(ok), True, False, {"is_success": ok}


def _episodes(env, n):
    for _ in range(n):
        env.reset()
        env.step(np.zeros(1, np.float32))


def test_the_start_moves_back_as_it_succeeds():
    cfg = CurriculumConfig(threshold=0.8, window=4, step_size=10, start_back=5)
    env = ReverseCurriculum(FakeDemoEnv(easy_from=0), cfg, lengths=[100, 60], seed=0)
    assert env.start == [94, 54] and env.progress == 0.0
    _episodes(env, 8)  # balanced: four episodes each, all succeed -> each start moves back once
    assert env.start == [84, 44]
    _episodes(env, 200)
    assert env.start == [0, 0] and env.progress == 1.0
    assert env.env.starts[0] in {(0, 94), (1, 54)}


def test_the_start_stays_where_it_fails():
    cfg = CurriculumConfig(threshold=0.8, window=4, step_size=10, start_back=5)
    fake = FakeDemoEnv(easy_from=70)  # demo 0 succeeds from step 70 on, demo 1 (60 steps) never
    env = ReverseCurriculum(fake, cfg, lengths=[100, 60], seed=0)
    _episodes(env, 200)
    assert env.start[0] == 64  # moved back while it succeeded: 94 -> 84 -> 74 -> 64, then fails from 64 on
    assert env.start[1] == 54  # never succeeded: never moved
    assert 0.0 < env.progress < 1.0
    _, info = env.reset()
    assert info["curriculum"]["start_step"] in (64, 54)


def test_a_rate_under_the_threshold_does_not_move_it():
    env = ReverseCurriculum(FakeDemoEnv(), CurriculumConfig(threshold=1.0, window=3), lengths=[50], seed=0)
    for ok in (True, True, False, True, True):
        assert not env.record(0, ok)
    assert env.record(0, True)  # the last three all succeeded


def test_bad_schedules_and_options_are_refused():
    with pytest.raises(ConfigError, match=r"curriculum.threshold=0.0 is out of range; allowed \[0.01, 1.0\]"):
        ReverseCurriculum(FakeDemoEnv(), CurriculumConfig(threshold=0.0), lengths=[5])
    with pytest.raises(ConfigError, match=r"curriculum.window=0 is out of range"):
        ReverseCurriculum(FakeDemoEnv(), CurriculumConfig(window=0), lengths=[5])
    with pytest.raises(ConfigError, match=r"curriculum.pick='random' is not allowed"):
        ReverseCurriculum(FakeDemoEnv(), CurriculumConfig(pick="random"), lengths=[5])
    env = ReverseCurriculum(FakeDemoEnv(), lengths=[5])
    with pytest.raises(ValueError, match="without options"):
        env.reset(options={"start": "reset"})
