"""The knot catalog is the one home of a knot: a throw-away knot defined in this file alone gets an env id,
a scripted policy, a class in the classifier and a place in the training configs."""

import gymnasium as gym
import pytest

import knotenv
from knotenv.eval.episode import run_episode
from knotenv.knots import catalog
from knotenv.knots.catalog import KnotSpec
from knotenv.knots.topology import parse_word, reverse_word
from knotenv.policies.loading import builtin_names, load_policy
from knotenv.policies.scripted import CLOSE, Phase, ScriptedKnotPolicy
from knotenv.training.config import resolve


class HitchPlan(ScriptedKnotPolicy):
    """A throw-away plan: grasp the pile and hold it."""

    knot = "hitch"

    def plan(self):
        return [Phase("grasp", 0.03, {"finger_grip": CLOSE}, wait_for="fingers_hold", timeout=0.1)]


HITCH = KnotSpec(
    name="hitch",
    title="a half hitch around the left warp (test only)",
    env_id="knotenv/HitchKnot-v0",
    words=("L-under←, L-over→",),
    tails_between=1,
    plan=f"{__name__}:HitchPlan",
)


@pytest.fixture
def hitch():
    knotenv.register_knot(HITCH)
    yield HITCH
    knotenv.unregister_knot("hitch")


def test_a_new_knot_is_one_catalog_entry_plus_one_plan(hitch):
    env = gym.make(hitch.env_id, fidelity="fast")
    assert env.unwrapped.knot is hitch and env.unwrapped.cfg.task.target == "hitch"
    assert "scripted-hitch" in builtin_names()
    policy = load_policy("scripted-hitch", env)
    assert isinstance(policy, HitchPlan)
    ep = run_episode(env, policy, seed=0, max_steps=5)
    assert ep.steps == 5 and ep.info["knot_class"] == "none"
    env.close()
    word = parse_word(hitch.words[0])
    assert catalog.class_of(word, 1) == "hitch"
    assert catalog.class_of(reverse_word(word), 1) == "hitch"  # read from the other tail
    assert catalog.class_of(word, 2) == "none"  # the tail rule is part of the knot
    cfg = resolve({"train.env_id": hitch.env_id, "residual.base": "scripted-hitch", "final_eval.baseline": "random"})
    assert cfg.residual.base == "scripted-hitch"


def test_after_removal_the_knot_is_gone_everywhere():
    knotenv.register_knot(HITCH)
    knotenv.unregister_knot("hitch")
    assert "scripted-hitch" not in builtin_names() and HITCH.env_id not in gym.registry
    with pytest.raises(ValueError, match="hitch"):
        resolve({"residual.base": "scripted-hitch"})


def test_the_builtin_knots_are_catalogued_once():
    assert catalog.names()[:2] == ["symmetric", "asymmetric"]
    for spec in catalog.specs():
        assert spec.env_id in gym.registry and spec.policy_name in builtin_names()


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(name="x", env_id="knotenv/SymmetricKnot-v0"), "already taken"),
        (dict(name="x", words=("L-under←, L-over→, R-over→, R-under←",)), "shares a crossing word"),
        (dict(name="none"), "identifier"),
        (dict(name="x", plan="no_colon"), "module:Class"),
        (dict(name="x", warps=4), "2 target warps"),
        (dict(name="x", words=("L-sideways→",)), "must look like"),
    ],
)
def test_bad_entries_are_refused(change, match):
    import dataclasses

    with pytest.raises(ValueError, match=match):
        catalog.add(dataclasses.replace(HITCH, **change))
    assert "x" not in catalog.names()
