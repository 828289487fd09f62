"""The knot potential φ and its weights (unit level, no simulation)."""

import dataclasses

import numpy as np
import pytest

from knotenv.config import TaskConfig
from knotenv.envs.rewards import potential


def test_potential_terms_and_the_seated_weight():
    cfg = TaskConfig()
    assert potential("none", (0.0, 0.0), False, cfg) == 0.0
    assert potential("none", (2.0, -0.5), False, cfg) == pytest.approx(0.75)  # clipped at one turn per warp
    assert potential("symmetric", (1.0, 1.0), False, cfg) == pytest.approx(1.5)
    assert potential("symmetric", (1.0, 1.0), True, cfg) == pytest.approx(1.5 + cfg.w_seated)
    assert potential("asymmetric", (1.0, 1.0), True, cfg) == pytest.approx(1.0)  # not the target: no bonus
    heavy = dataclasses.replace(cfg, w_seated=2.0)
    assert potential("symmetric", (1.0, 1.0), True, heavy) == pytest.approx(3.5)


def _terms(cfg, **kw):
    from knotenv.envs.rewards import reward_terms

    args = dict(phi=1.0, phi_prev=0.5, success=False, failure=False, max_tension=20.0, nominal_tension=15.0)
    args.update(kw)
    return reward_terms(cfg, action=np.full(12, 0.5), **args)


def test_reward_modes_pick_their_terms():
    dense = _terms(TaskConfig())
    assert list(dense) == ["progress", "success", "tension", "action", "failure"]
    assert dense["progress"] == pytest.approx(0.5) and dense["tension"] < 0 and dense["action"] < 0
    staged = _terms(TaskConfig(reward_mode="staged", w_stage=2.0), new_stages=2)
    assert list(staged) == ["stage", "success", "tension", "action", "failure"]
    assert staged["stage"] == pytest.approx(4.0)
    assert _terms(TaskConfig(reward_mode="staged", w_stage=2.0), new_stages=0)["stage"] == 0.0
    assert _terms(TaskConfig(reward_mode="staged", w_stage=0.5), new_stages=2)["stage"] == pytest.approx(1.0)
    sparse = _terms(TaskConfig(reward_mode="sparse"), success=True, failure=True)
    assert sparse == {"success": TaskConfig().w_success}
    assert _terms(TaskConfig(reward_mode="sparse")) == {"success": 0.0}


def test_reward_mode_and_stage_weight_are_checked():
    from knotenv.config import ConfigError, make_config

    with pytest.raises(ConfigError, match=r"task.reward_mode='shaped' is not allowed; choose one of"):
        make_config({"task.reward_mode": "shaped"})
    with pytest.raises(ConfigError, match=r"task.w_stage=-1.0 is out of range; allowed \[0.0, 1000.0\]"):
        make_config({"task.w_stage": -1.0})
    with pytest.raises(ConfigError, match=r"task.goal_stage='knotted' is not allowed; choose one of \['wrap_first'"):
        make_config({"task.goal_stage": "knotted"})
