"""End to end: the scripted knots really tie, verify (topology + pull test), and spoiled knots do not."""

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.policies.scripted import AsymmetricKnotPolicy, Phase, SymmetricKnotPolicy
from tests.knot_poses import LOOSE_16


def run(env, policy, seed, trace: list | None = None):
    obs, info = env.reset(seed=seed)
    while True:
        a, _ = policy.predict(obs)
        obs, r, te, tr, info = env.step(a)
        if trace is not None:
            trace.append(info)
        if te or tr:
            return info


def test_scripted_symmetric_knot_at_level_0_fast_holds_the_pull_with_the_weaver_clear():
    """Fast fidelity: the knot is symmetric at the pull, the weaver moved clear first, and it holds both pulls.
    Before the pull, each step's gap is given once the yarn has a knot class, and is None before."""
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    trace = []
    info = run(env, SymmetricKnotPolicy(env), 0, trace)
    pull = env.unwrapped._pull
    assert pull is not None and pull.class_before == "symmetric", info
    assert pull.holds, pull.reason
    assert np.isfinite(info["knot_gap"])
    assert info["pull_time"] > env.unwrapped.cfg.task.clear_time
    before = trace[:-1]
    unknotted = [i["knot_gap"] for i in before if i["knot_class"] == "none"]
    knotted = [i["knot_gap"] for i in before if i["knot_class"] != "none"]
    assert unknotted and knotted
    assert all(g is None for g in unknotted) and all(isinstance(g, float) for g in knotted)


def test_scripted_symmetric_knot_at_level_0_fast_succeeds_and_is_tight():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    info = run(env, SymmetricKnotPolicy(env), 0)
    assert info["is_success"], info["failure_reason"]
    assert info["knot_gap"] <= env.unwrapped.cfg.task.max_gap


def test_at_16_yarn_segments_the_fast_knot_is_too_loose_to_count():
    """Why fast fidelity keeps more than 16 yarn segments: at 16 the knot holds both pulls but never seats."""
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", config=LOOSE_16)
    info = run(env, SymmetricKnotPolicy(env), 0)
    assert not info["is_success"] and env.unwrapped._pull.holds, info["failure_reason"]
    assert info["knot_gap"] > env.unwrapped.cfg.task.max_gap, info["knot_gap"]


def test_scripted_symmetric_knot_takes_at_most_2_s():
    """Issue #11's knot-time target: first grasp to the weaver starting to clear, in sim time."""
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    info = run(env, SymmetricKnotPolicy(env), 0)
    assert info["knot_time"] is not None and info["knot_time"] <= 2.0, info["knot_time"]


@pytest.mark.slow
def test_scripted_symmetric_knot_at_standard_fidelity_is_verified_and_tight():
    env = gym.make("knotenv/SymmetricKnot-v0")
    info = run(env, SymmetricKnotPolicy(env), 0)
    assert info["is_success"], info["failure_reason"]
    assert info["knot_gap"] <= env.unwrapped.cfg.task.max_gap


class NeverWrapped(SymmetricKnotPolicy):
    """The drop's wrap check can never pass, so the plan must retry from legs_back, twice, then go on."""

    WRAPPED = 2.0


def test_a_failed_wrap_check_retries_the_wrap_twice_then_goes_on():
    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    pol = NeverWrapped(env)
    obs, info = env.reset(seed=0)
    names = []
    for _ in range(400):
        a, _ = pol.predict(obs)
        if not names or names[-1] != pol.phase_name():
            names.append(pol.phase_name())
        obs, r, te, tr, info = env.step(a)
        if te or tr or "tails_out" in names:
            break
    assert names.count("drop") == 3 and names.count("legs_back") == 3, names
    assert names[-1] == "tails_out"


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
    """A regression guard (6/10 when written); the figure of record is the 200-episode harness run (README)."""
    env = gym.make("knotenv/SymmetricKnot-v0", randomize=1)
    pol = SymmetricKnotPolicy(env)
    wins = sum(run(env, pol, 10000 + s)["is_success"] for s in range(10))
    assert wins >= 6


def test_scripted_asymmetric_knot_at_level_1_fast_is_verified_by_the_woven_test():
    """The Persian plan ties an asymmetric knot that reaches the woven hold test, its success check. At fast,
    level 1, seeds 10000-10005 verified 4 of 6 (the others: the weft overlapping a springing tail by more than the
    contact margin); the figures of record are the harness runs in docs/results.md."""
    env = gym.make("knotenv/AsymmetricKnot-v0", fidelity="fast", randomize=1)
    reached = verified = 0
    for seed in range(10000, 10006):
        info = run(env, AsymmetricKnotPolicy(env), seed)
        pull = env.unwrapped._pull
        if pull is not None and pull.class_before == "asymmetric":
            reached += 1
            assert info["hold_test"] == "woven"
        verified += bool(info["is_success"])
    assert reached >= 5 and verified >= 3, (reached, verified)


@pytest.mark.slow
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
