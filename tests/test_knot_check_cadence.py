"""``task.knot_check_every``: the knot's class and height are observed every k env steps while the yarn is held.

The lever must leave what a policy sees and what ends an episode exactly as they were: the same scripted
episode at k = 1 and k = 4 gives the same observations, terminations and verified knot, and the same shaped
return (the potential telescopes); only the info's class (and the reward's timing) may lag, by fewer than k steps.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.config import ConfigError, make_config
from knotenv.policies.loading import scripted_policy


def _episode(k: int):
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", randomize=1, config={"task.knot_check_every": k})
    obs, _ = env.reset(seed=10000)
    policy = scripted_policy("symmetric", env)
    done, state, i = False, None, 0
    while not done:
        a, state = policy.predict(obs, state=state, episode_start=np.array([i == 0]), deterministic=True)
        obs, r, term, trunc, info = env.step(a)
        done, i = term or trunc, i + 1
        yield obs, r, term, trunc, info
    env.close()


def test_the_cadence_changes_no_observation_or_termination():
    exact, lagged = list(_episode(1)), list(_episode(4))
    assert len(exact) == len(lagged)
    for (o1, _, t1, u1, _), (o4, _, t4, u4, _) in zip(exact, lagged, strict=True):
        np.testing.assert_array_equal(o1, o4)
        assert (t1, u1) == (t4, u4)
    last1, last4 = exact[-1][4], lagged[-1][4]
    assert last1["is_success"] and last4["is_success"]
    assert last1["knot_class"] == last4["knot_class"] and last1["knot_gap"] == last4["knot_gap"]
    assert sum(r for _, r, *_ in exact) == pytest.approx(sum(r for _, r, *_ in lagged), abs=1e-9)
    # while held, the info's knot lags the exact one by fewer than 4 steps, and it does lag
    h1 = [info["knot_height"] for *_, info in exact]
    h4 = [info["knot_height"] for *_, info in lagged]
    lagging = [i for i in range(3, len(h1)) if h4[i] != h1[i]]  # (the first steps may lag the reset)
    assert len(lagging) > len(h1) // 2
    for i in lagging:
        assert h4[i] in h1[max(0, i - 3) : i]
    c1 = [info["knot_class"] for *_, info in exact]
    c4 = [info["knot_class"] for *_, info in lagged]
    assert c1.index("symmetric") <= c4.index("symmetric") < c1.index("symmetric") + 4


def test_a_zero_cadence_is_refused():
    with pytest.raises(ConfigError, match=r"task\.knot_check_every=0 is out of range; allowed \[1, 50\]"):
        make_config({"task.knot_check_every": 0})
