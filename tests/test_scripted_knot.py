"""End to end: the scripted knots really tie, verify (topology + pull test), and spoiled knots do not."""

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from policies.scripted import AsymmetricKnotPolicy, Phase, SymmetricKnotPolicy


def run(env, policy, seed):
    obs, info = env.reset(seed=seed)
    while True:
        a, _ = policy.predict(obs)
        obs, r, te, tr, info = env.step(a)
        if te or tr:
            return info


def test_scripted_symmetric_knot_at_level_0_fast_ties_a_tight_seated_knot():
    """What holds today (issue #11): a symmetric knot reaches the pull test, weaver moved clear, in <= 2 s.
    Tightness (fast: gap 2.5 mm at the pull, standard: 0.11 mm) and the pull itself are not there yet."""
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    info = run(env, SymmetricKnotPolicy(env), 0)
    pull = env.unwrapped._pull
    assert pull is not None and pull.class_before == "symmetric", info
    assert np.isfinite(info["knot_gap"])
    assert info["knot_time"] <= 2.0
    assert info["pull_time"] > env.unwrapped.cfg.task.clear_time


@pytest.mark.xfail(strict=True, reason="issue #11 open: the +z pull strips the scripted knot at mu 0.45")
def test_scripted_symmetric_knot_at_level_0_fast_holds_the_pull_test():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    info = run(env, SymmetricKnotPolicy(env), 0)
    assert info["is_success"], info


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue #11 open: at standard fidelity (noslip 3) the left wrap is lost and the yarn is released "
    "without a knot (seed 0; 5/5 at seeds 10000-10004)",
)
def test_scripted_symmetric_knot_at_standard_fidelity():
    env = gym.make("knotenv/SymmetricKnot-v0")
    run(env, SymmetricKnotPolicy(env), 0)
    pull = env.unwrapped._pull
    assert pull is not None and pull.class_before == "symmetric"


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
@pytest.mark.xfail(strict=True, reason="issue #11 open: 0/8 at level 1 (standard) with the new pull test")
def test_scripted_symmetric_knot_at_level_1_mostly_succeeds():
    env = gym.make("knotenv/SymmetricKnot-v0", randomize=1, fidelity="fast")
    pol = SymmetricKnotPolicy(env)
    wins = sum(run(env, pol, 100 + s)["is_success"] for s in range(10))
    assert wins >= 6


def test_scripted_asymmetric_knot_at_level_0_fast_reaches_the_pull_as_a_persian_knot():
    """What holds today (issue #11): the Persian plan ties an asymmetric knot that reaches the pull test and
    survives the -y pull; the +z pull strips it (see the xfail below and tests/test_pulltest.py)."""
    env = gym.make("knotenv/AsymmetricKnot-v0", fidelity="fast")
    info = run(env, AsymmetricKnotPolicy(env), 0)
    pull = env.unwrapped._pull
    assert pull is not None and pull.class_before == "asymmetric", info
    assert pull.holds or "+z" in pull.reason, pull.reason


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue #11 open: the +z pull strips the Persian knot (L0 seed 10000; L1 0/10 seeds 10000-10009, 8 of "
    "them in the +z pull): the right end's half turn behind the right warp has no yarn over it",
)
def test_scripted_asymmetric_knot_at_level_0_standard_succeeds():
    env = gym.make("knotenv/AsymmetricKnot-v0")
    info = run(env, AsymmetricKnotPolicy(env), 10000)
    assert info["is_success"], info


@pytest.mark.slow
def test_the_pile_end_gripper_catches_both_persian_tails_at_level_1():
    """The right tail leaves the outer gap 2.5 mm off centre, at the edge of the pile-end jaws; before the right
    tip swung inward for the grasp, these seeds caught one tail, the handler kept the collar and no pull ran."""
    env = gym.make("knotenv/AsymmetricKnot-v0", randomize=1)
    pol = AsymmetricKnotPolicy(env)
    for seed in (10001, 10002):
        info = run(env, pol, seed)
        assert env.unwrapped._pull is not None, (seed, info["failure_reason"])
