"""End to end: the scripted knots really tie, verify (topology + pull test), and spoiled knots do not."""

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from policies.scripted import Phase, SymmetricKnotPolicy


def run(env, policy, seed):
    obs, info = env.reset(seed=seed)
    while True:
        a, _ = policy.predict(obs)
        obs, r, te, tr, info = env.step(a)
        if te or tr:
            return info


def test_ten_scripted_symmetric_knots_at_level_0_fast():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    pol = SymmetricKnotPolicy(env)
    for seed in range(10):
        info = run(env, pol, seed)
        assert info["is_success"], info
        assert info["knot_class"] == "symmetric" and info["knot_holds"] is True and info["tails_between"]
        assert info["knot_time"] <= 2.0
        assert info["knot_height"] < env.unwrapped.cfg.task.seated_height
        # the windings agree with the topology: one turn around each warp, same sense in yarn order
        wl, wr = info["wraps"]
        assert np.sign(wl) == np.sign(wr) and abs(wl) > 0.5 and abs(wr) > 0.5


def test_scripted_symmetric_knot_at_standard_fidelity():
    env = gym.make("knotenv/SymmetricKnot-v0")
    info = run(env, SymmetricKnotPolicy(env), 0)
    assert info["is_success"] and info["knot_class"] == "symmetric" and info["knot_holds"] is True


class SkipRightWrap(SymmetricKnotPolicy):
    """A deliberately spoiled knot: the right finger never carries its end around the right warp."""

    def plan(self):
        out = []
        for ph in super().plan():
            t = {k: v for k, v in ph.targets.items() if not k.startswith("finger_r")}
            out.append(Phase(ph.name, ph.duration, t, ph.wait_for, ph.timeout))
        return out


def test_a_spoiled_knot_is_never_called_symmetric():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    pol = SkipRightWrap(env)
    obs, info = env.reset(seed=0)
    seen = set()
    while True:
        a, _ = pol.predict(obs)
        obs, r, te, tr, info = env.step(a)
        seen.add(info["knot_class"])
        if te or tr:
            break
    assert "symmetric" not in seen
    assert not info["is_success"]


@pytest.mark.slow
def test_scripted_symmetric_knot_at_level_1_mostly_succeeds():
    env = gym.make("knotenv/SymmetricKnot-v0", randomize=1, fidelity="fast")
    pol = SymmetricKnotPolicy(env)
    wins = sum(run(env, pol, 100 + s)["is_success"] for s in range(10))
    assert wins >= 6
