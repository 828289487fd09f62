"""Start states from demonstrations: the demo bank, exact continuation, stage starts, and evaluation's reset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from knotenv.config import ConfigError
from knotenv.envs.demo_start import load_bank, write_bank
from knotenv.eval.episode import run_episode
from knotenv.eval.harness import evaluate_policy
from knotenv.learning.demo_bank import record_demo_bank
from knotenv.policies.loading import scripted_policy

ENV = "knotenv/SymmetricKnot-v0"


@pytest.fixture(scope="module")
def bank_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("bank") / "symmetric_L1.npz"
    meta = record_demo_bank(path, knot="symmetric", seeds=[50000, 50001], randomize=1, fidelity="fast")
    assert meta["seeds"] == [50000, 50001] and all(meta["successes"])
    return path


@pytest.fixture(scope="module")
def reference_end():
    """The last info of demonstration 1 (seed 50001) played from the standard reset."""
    full = gym.make(ENV, randomize=1, fidelity="fast")
    pol = scripted_policy("symmetric", full)
    obs, _ = full.reset(seed=50001)
    pol.reset()
    done = False
    while not done:
        obs, _, te, tr, info = full.step(pol.predict(obs)[0])
        done = te or tr
    return info


@pytest.fixture()
def env(bank_path):
    e = gym.make(ENV, randomize=1, fidelity="fast")
    e.unwrapped.set_demo_bank(bank_path)
    yield e
    e.close()


def test_the_bank_file_holds_every_step(bank_path):
    bank = load_bank(bank_path)
    assert bank.meta["format"] == "knotenv-demo-bank/1" and bank.n_demos == 2
    for d in range(2):
        rows = bank.rows_of(d)
        assert list(bank.arrays["step"][rows]) == list(range(bank.meta["lengths"][d]))
    assert bank.arrays["state"].dtype == np.float64 and bank.arrays["obs"].shape[0] == len(bank)


@pytest.mark.parametrize("step", [0, 1, 57, 150])
def test_continuing_the_demo_reproduces_it_exactly(env, bank_path, reference_end, step):
    bank = load_bank(bank_path)
    rows = bank.rows_of(1)
    obs, info = env.reset(seed=3, options={"start": "demo", "demo": 1, "step": step})
    assert env.unwrapped.demo_start == {"demo": 1, "step": step, "row": int(rows[step])}
    assert np.array_equal(obs, bank.arrays["obs"][rows[step]])
    assert info["stage"] == int(bank.arrays["book_reached"][rows[step]])
    for j in range(step, len(rows)):
        obs, _, te, tr, info = env.step(bank.arrays["action"][rows[j]])
        if j + 1 < len(rows):
            assert np.array_equal(obs, bank.arrays["obs"][rows[j + 1]]), f"step {j + 1} differs"
            assert not (te or tr)
    assert te and info["is_success"]  # the restored bookkeeping (grasp time, timers, stage) ends it the same way
    ref = reference_end
    assert info["knot_time"] == ref["knot_time"] and info["knot_gap"] == ref["knot_gap"] and info["stage"] == 6


def test_a_stage_start_begins_where_a_demo_reached_the_stages_before(env, bank_path):
    bank = load_bank(bank_path)
    reached = bank.arrays["book_reached"]
    for stage, k in (("wrap_first", 0), ("tight", 3), ("seated", 4)):
        for _ in range(3):
            obs, info = env.reset(options={"start": "demo", "stage": stage})
            row = env.unwrapped.demo_start["row"]
            rows = bank.rows_of(env.unwrapped.demo_start["demo"])
            assert row == rows[np.argmax(reached[rows] >= k)] and info["stage"] >= k
    steps = set()
    for _ in range(8):
        env.reset(options={"start": "demo", "stage": "uniform"})
        steps.add((env.unwrapped.demo_start["demo"], env.unwrapped.demo_start["step"]))
    assert len(steps) >= 6  # drawn over all stored steps
    env.reset(seed=0)  # no options: the standard reset again
    assert env.unwrapped.demo_start is None and env.unwrapped.sim.time == 0.0


def test_the_start_config_fields(bank_path):
    e = gym.make(ENV, randomize=1, fidelity="fast", config={"start.mode": "demo", "start.demos": str(bank_path)})
    _, info = e.reset(seed=1)
    assert e.unwrapped.demo_start is not None  # start.mode 'demo': every reset without options
    e2 = gym.make(
        ENV,
        randomize=1,
        fidelity="fast",
        config={"start.mode": "demo", "start.demos": str(bank_path), "start.stage": "seated"},
    )
    _, info = e2.reset(seed=1)
    assert info["stage"] >= 4
    _, info = e2.reset(seed=1, options={"start": "reset"})  # the option overrides start.mode
    assert e2.unwrapped.demo_start is None and info["stage"] == 0
    with pytest.raises(ConfigError, match=r"start.mode='demos' is not allowed; choose one of \['reset', 'demo'\]"):
        gym.make(ENV, config={"start.mode": "demos"})
    with pytest.raises(ConfigError, match=r"start.stage='middle' is not allowed; choose one of \['uniform'"):
        gym.make(ENV, config={"start.stage": "middle"})
    with pytest.raises(ValueError, match="start.demos"):
        gym.make(ENV, config={"start.mode": "demo"}).reset()


def test_bad_demo_starts_are_refused(env, bank_path, tmp_path):
    with pytest.raises(ValueError, match="not a stage of this knot"):
        env.reset(options={"start": "demo", "stage": "pass_second"})
    with pytest.raises(ValueError, match="go together"):
        env.reset(options={"start": "demo", "demo": 0})
    with pytest.raises(ValueError, match="no stored step 9999"):
        env.reset(options={"start": "demo", "demo": 0, "step": 9999})
    with pytest.raises(ValueError, match=r"demo=5 is out of range; allowed \[0, 1\]"):
        env.reset(options={"start": "demo", "demo": 5, "step": 0})
    with pytest.raises(ValueError, match="start='bank' is not allowed"):
        env.reset(options={"start": "bank"})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"begin": "demo"})
    with pytest.raises(ValueError, match="randomize=1, the env has 2"):
        gym.make(ENV, randomize=2, fidelity="fast").unwrapped.set_demo_bank(bank_path)
    with pytest.raises(ValueError, match="warp.tension"):
        gym.make(ENV, randomize=1, fidelity="fast", config={"warp.tension": 12.0}).unwrapped.set_demo_bank(bank_path)
    with pytest.raises(ValueError, match="is for knot 'symmetric'"):
        gym.make("knotenv/AsymmetricKnot-v0", randomize=1, fidelity="fast").unwrapped.set_demo_bank(bank_path)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a demo bank"):
        load_bank(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="at least one"):
        write_bank(tmp_path / "empty.npz", {}, [])
    # the task section may differ: a ladder env starts from the same bank
    ladder = gym.make("knotenv/SymmetricKnot-Tight-v0", randomize=1, fidelity="fast")
    ladder.unwrapped.set_demo_bank(bank_path)
    _, info = ladder.reset(options={"start": "demo", "stage": "tight"})
    assert info["stage"] == 3


class _Options(gym.Wrapper):
    """Records the options of every reset."""

    seen: list = []

    def reset(self, *, seed=None, options=None):
        self.seen.append(options)
        return self.env.reset(seed=seed, options=options)


def test_evaluation_uses_the_standard_reset(bank_path):
    env = _Options(gym.make(ENV, randomize=1, fidelity="fast", config={"task.time_limit": 0.5}))
    run_episode(env, scripted_policy("symmetric", env), seed=1)
    assert _Options.seen == [None] and env.unwrapped.demo_start is None and env.unwrapped.sim.time > 0
    with pytest.raises(ValueError, match="start.mode='demo' is not allowed in an evaluation"):
        evaluate_policy(
            "scripted-symmetric", ENV, 1, 0, 1, "fast", config={"start.mode": "demo", "start.demos": str(bank_path)}
        )


def test_the_reverse_curriculum_starts_from_the_bank(env):
    from knotenv.envs.curriculum import ReverseCurriculum

    cur = ReverseCurriculum(env, seed=0)
    bank = env.unwrapped.demo_bank
    assert cur.lengths == [len(bank.rows_of(d)) for d in range(2)]
    _, info = cur.reset()
    d = info["curriculum"]["demo"]
    assert env.unwrapped.demo_start["step"] == cur.lengths[d] - 1 - cur.config.start_back
