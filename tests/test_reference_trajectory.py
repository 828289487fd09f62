"""The refactor guard: the stored reference trajectories replay (see tests/reference_trajectory.py).

Across machines they must agree to a few float32 ulps, with the discrete outcome (knot class per step,
termination, episode length) exact. Within one process the same seed must give the same trajectory bit for bit.
"""

import json

import numpy as np
import pytest

from tests.reference_trajectory import CASES, META_KEY, PATH, compare, record


@pytest.mark.parametrize("case", sorted(CASES))
def test_reference_trajectories_replay(case):
    compare(case, record(case), np.load(PATH))


@pytest.mark.parametrize("case", sorted(CASES))
def test_same_seed_same_trajectory_bit_for_bit_in_one_process(case):
    first, second = record(case), record(case)
    for key in first:
        assert np.array_equal(first[key], second[key]), key


def test_the_references_say_where_they_were_recorded():
    meta = json.loads(str(np.load(PATH)[META_KEY]))
    assert meta["cpu_model"] and meta["python"] and meta["date"]
    assert meta["versions"]["mujoco"] and meta["versions"]["numpy"]


def test_the_comparison_allows_a_few_ulps_and_nothing_more():
    case = "asymmetric_L0_seed0"
    ref = record(case)
    near = dict(ref)
    obs = ref[f"{case}/obs"]
    near[f"{case}/obs"] = np.nextafter(obs, np.float32(np.inf), dtype=np.float32)  # 1 ulp up everywhere
    compare(case, near, ref)
    far = dict(ref)
    far[f"{case}/obs"] = obs * np.float32(1 + 1e-4)
    with pytest.raises(AssertionError):
        compare(case, far, ref)
    other_class = dict(ref)
    classes = ref[f"{case}/knot_class"].copy()
    classes[-1] = "symmetric"
    other_class[f"{case}/knot_class"] = classes
    with pytest.raises(AssertionError):
        compare(case, other_class, ref)


def test_a_changed_physics_parameter_is_caught(monkeypatch):
    """The guard can fail: a 5 % heavier yarn gives a different trajectory."""
    import knotenv.config as c

    orig = c.make_config

    def heavier(config=None, fidelity="standard"):
        cfg = orig(config, fidelity=fidelity)
        cfg.yarn.density *= 1.05
        return cfg

    monkeypatch.setattr("knotenv.envs.knot.make_config", heavier)
    with pytest.raises(AssertionError):
        compare("symmetric_L1_seed3", record("symmetric_L1_seed3"), np.load(PATH))
