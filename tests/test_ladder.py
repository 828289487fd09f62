"""The task ladder in the env: info["stage"/"stage_name"/"stages"], task.goal_stage and its env ids, reward modes."""

from __future__ import annotations

import gymnasium as gym
import pytest

import knotenv
from knotenv.config import ConfigError
from knotenv.knots import catalog, stages
from knotenv.policies.loading import scripted_policy


def _run(env_id: str, knot: str = "symmetric", seed: int = 10000, **kw):
    env = gym.make(env_id, randomize=1, fidelity="fast", **kw)
    pol = scripted_policy(knot, env)
    obs, info = env.reset(seed=seed)
    pol.reset()
    infos, rewards = [info], []
    while True:
        a, _ = pol.predict(obs)
        obs, r, te, tr, info = env.step(a)
        infos.append(info)
        rewards.append(r)
        assert r == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
        if te or tr:
            env.close()
            return infos, rewards


def test_every_catalogued_knot_registers_its_ladder():
    for spec in catalog.specs():
        ids = knotenv.ladder_env_ids(spec)
        assert list(ids) == list(stages.stage_names(spec)) and ids["holds"] == spec.env_id
        for stage, env_id in ids.items():
            assert env_id in gym.registry
            if stage != "holds":
                assert gym.registry[env_id].kwargs == {"target": spec.name, "goal_stage": stage}
    assert knotenv.ladder_env_id("symmetric", "wrap_first") == "knotenv/SymmetricKnot-WrapFirst-v0"
    with pytest.raises(ValueError, match="pass_second"):
        knotenv.ladder_env_id("symmetric", "pass_second")


def test_the_scripted_knot_climbs_the_whole_ladder():
    infos, _ = _run("knotenv/SymmetricKnot-v0")
    reached = [i["stage"] for i in infos]
    assert reached == sorted(reached) and reached[0] == 0  # the highest stage so far never goes down
    assert infos[-1]["is_success"] and reached[-1] == 6 and infos[-1]["stage_name"] == "holds"
    assert all(infos[-1]["stages"].values())
    assert set(infos[0]["stages"]) == set(stages.stage_names("symmetric")) and not any(infos[0]["stages"].values())
    # every stage is reached on some step before the last (none is skipped by the pull-test step alone)
    assert set(reached) >= {0, 2, 3, 4, 5, 6}


def test_a_ladder_env_ends_with_success_at_its_goal():
    infos, rewards = _run("knotenv/SymmetricKnot-WrapFirst-v0")
    last = infos[-1]
    assert last["is_success"] and last["failure_reason"] is None and last["stages"]["wrap_first"]
    assert last["sim_time"] < 1.0 and last["knot_holds"] is None  # long before the pull test
    assert not any(i["is_success"] for i in infos[:-1])
    # task.goal_stage does the same without the env id; a later goal ends later
    infos2, _ = _run("knotenv/SymmetricKnot-v0", config={"task.goal_stage": "tails_out"})
    assert infos2[-1]["is_success"] and infos2[-1]["stages"]["tails_out"] and len(infos2) > len(infos)


def test_a_goal_the_knot_has_not_is_refused():
    with pytest.raises(ValueError, match="pass_second"):
        gym.make("knotenv/SymmetricKnot-v0", goal_stage="pass_second")
    with pytest.raises(ConfigError, match="task.goal_stage"):
        gym.make("knotenv/SymmetricKnot-v0", config={"task.goal_stage": "done"})


def test_staged_and_sparse_rewards_in_the_env():
    infos, rewards = _run("knotenv/SymmetricKnot-v0", config={"task.reward_mode": "staged", "task.w_stage": 2.0})
    stage_bonus = sum(i["reward_terms"]["stage"] for i in infos[1:])
    assert stage_bonus == pytest.approx(2.0 * 5)  # five stages before the goal (holds, rewarded by success)
    assert all("progress" not in i["reward_terms"] for i in infos[1:])
    infos, rewards = _run("knotenv/SymmetricKnot-v0", config={"task.reward_mode": "sparse"})
    assert all(set(i["reward_terms"]) == {"success"} for i in infos[1:])
    assert rewards[-1] == pytest.approx(10.0) and sum(rewards[:-1]) == 0.0
