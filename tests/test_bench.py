"""The benchmark command: its quick mode writes well-formed JSON with positive, finite figures.

No timing thresholds: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from knotenv.bench import run as bench
from knotenv.bench.util import loglog_slope, summary, write_json_atomic

TOP_LEVEL = ("rtf_standard", "rtf_fast", "env_overhead", "physics_steps_per_s")
BLOCKS = (
    "machine",
    "load",
    "command",
    "episodes",
    "knots_per_core_hour",
    "profile",
    "parallel",
    "memory",
    "cost_growth",
    "levers",
    "training",
    "fast_model",
    "standard_model",
    "core_scaling",
)
# figures that may legitimately be zero: a scripted knot that fails scores 0 knots per hour (a result, not a
# bench fault), and a second env may reuse memory the allocator already holds
MAY_BE_ZERO = ("knots_per_core_hour", "knots_per_cpu_hour", "second_env_created_mb", "second_env_peak_mb")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    assert bench.main(["--quick", "--json", str(out)]) == 0
    return json.loads(out.read_text())


def _figures(obj, path=""):
    """Every ``{"median", "min", "max", "runs"}`` dict in the result, with its path."""
    if isinstance(obj, dict):
        if {"median", "min", "max", "runs"} <= obj.keys():
            yield path, obj
        for k, v in obj.items():
            yield from _figures(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _figures(v, f"{path}[{i}]")


def test_required_keys_and_plain_numbers(quick):
    for k in TOP_LEVEL:
        assert isinstance(quick[k], float), k
        assert math.isfinite(quick[k]), k
    for k in BLOCKS:
        assert k in quick, k
    assert quick["mode"] == "quick"
    assert set(quick["episodes"]) == {"standard", "fast"}
    for fid, blk in quick["episodes"].items():
        assert blk["timestep"] > 0 and blk["frame_skip"] >= 1, fid
    m = quick["machine"]
    assert m["cpu_count"] >= 1 and m["cpu_model"] and m["python"]
    assert {"mujoco", "numpy", "gymnasium", "torch"} <= m["versions"].keys()
    assert "--quick" in quick["command"]


def test_top_level_figures_are_the_medians(quick):
    std, fast = quick["episodes"]["standard"]["figures"], quick["episodes"]["fast"]["figures"]
    assert quick["rtf_standard"] == std["rtf"]["median"] > 0
    assert quick["rtf_fast"] == fast["rtf"]["median"] > 0
    assert quick["physics_steps_per_s"] == std["physics_steps_per_s"]["median"] > 0
    # the env runs the same physics plus its own work: not much faster than bare mj_step, and not twice as slow
    assert quick["env_overhead"] == std["env_overhead"]["median"]
    assert -0.3 < quick["env_overhead"] < 1.0


def test_every_figure_positive_and_finite(quick):
    figs = list(_figures(quick))
    assert len(figs) > 20
    for path, f in figs:
        assert f["runs"] >= 1, path
        assert f["min"] <= f["median"] <= f["max"], path
        for v in (f["median"], f["min"], f["max"]):
            assert isinstance(v, (int, float)) and math.isfinite(v), path
            if "env_overhead" in path:
                assert -0.3 < v < 1.0, path
            elif "extra_step" in path:  # a ratio - 1: > -1, may be ~0 or below under load noise
                assert v > -1.0, path
            elif any(k in path for k in MAY_BE_ZERO):
                assert v >= 0.0, path
            else:
                assert v > 0.0, path


def test_profile_shares_and_sweeps(quick):
    for fid, p in quick["profile"].items():
        parts = p["collision_share"] + p["constraint_share"] + p["rest_share"]
        assert parts == pytest.approx(1.0, abs=1e-6), fid
        assert 0.0 <= p["python_share"]["median"] < 1.0, fid
    for fid, blk in quick["episodes"].items():
        for r in blk["runs"]:
            assert r["replay_max_qpos_deviation"] == 0.0, fid  # the shadow replay is the episode's own workload
    for name in ("segments", "warps"):
        blk = quick["cost_growth"][name]
        assert all("skipped" in p or "time_per_step_s" in p for p in blk["points"]), name
        assert blk["loglog_slope"] is None or math.isfinite(blk["loglog_slope"]), name  # None: < 2 stable points
    for blk in quick["parallel"].values():
        assert blk["ratio_2env_vs_1env"] > 0
    cs = quick["core_scaling"]
    assert 0 < cs["scaling"]["median"] == quick["core_scaling_2proc"] and cs["pair_env_steps_per_s"]["median"] > 0


def test_fast_model_block_plays_the_old_fast_model_against_the_new(quick):
    from knotenv.bench.interleave import FAST_BEFORE
    from knotenv.config import make_config

    fm = quick["fast_model"]
    assert fm["old"] == FAST_BEFORE and fm["new"] == {}
    assert make_config(FAST_BEFORE, "fast").sim.timestep < make_config(None, "fast").sim.timestep
    assert quick["speedup_fast_model"] == fm["speedup"] > 0


def test_standard_model_block_plays_the_old_standard_model_against_the_new(quick):
    from knotenv.bench.interleave import STANDARD_BEFORE
    from knotenv.config import make_config

    sm = quick["standard_model"]
    assert sm["old"] == STANDARD_BEFORE and sm["new"] == {} and sm["fidelity"] == "standard"
    old, new = make_config(STANDARD_BEFORE), make_config()
    assert old.sim.timestep < new.sim.timestep and old.yarn.tail_segments == 0 < new.yarn.tail_segments
    # the fields standard changed with the hinge pairs, at their old values: ball joints, noslip throughout,
    # MuJoCo's own Jacobian layout
    assert (old.yarn.joint_type, old.sim.noslip_phase, old.sim.jacobian) == ("ball", "always", "auto")
    assert (new.yarn.joint_type, new.sim.noslip_phase, new.sim.jacobian) == ("hinge_pair", "pull", "dense")
    assert old.sim.timestep * old.sim.frame_skip == pytest.approx(new.sim.timestep * new.sim.frame_skip)
    assert quick["speedup_standard_model"] == sm["speedup"] > 0


def test_training_block_is_the_main_jobs_config(quick):
    from knotenv.bench.training import main_job_config

    tr = quick["training"]
    main = main_job_config(2, 1).train.rollout  # the main job's rollouts (async), and the other mode beside them
    other = {"lockstep": "async", "async": "lockstep"}[main]
    assert set(tr["layouts"]) == {"1_envs", "2_envs", f"2_envs_{other}"}
    for blk in tr["layouts"].values():
        assert blk["env_steps"] == blk["n_steps"] * blk["n_envs"] * tr["rollouts"]  # every rollout ran
        assert blk["vec_env"] == "subproc" and blk["env_steps_per_s"] > 0
        # the CPU per step splits into the learner process and the sub-env workers
        assert blk["learner_cpu_ms_per_step"] > 0 and blk["env_cpu_ms_per_step"] > 0
    assert tr["layouts"]["2_envs"]["rollout"] == main and tr["layouts"][f"2_envs_{other}"]["rollout"] == other
    assert quick["training_async_vs_lockstep"] == tr["ratio_async_vs_lockstep"] > 0
    assert quick["training_steps_per_s_2env"] == tr["layouts"]["2_envs"]["env_steps_per_s"]
    cfg = main_job_config(2, 3, 128)
    assert (cfg.train.total_timesteps, cfg.eval.freq, cfg.train.randomize) == (768, 0, 1)  # default.yaml's level
    with pytest.raises(ValueError, match="rollouts"):
        main_job_config(2, 0)


def test_pixel_cost_block(quick):
    px = quick["pixels"]
    if "skipped" in px:
        assert "OpenGL" in px["skipped"] or "MUJOCO_GL" in px["skipped"]  # only a missing GL backend skips it
        return
    assert set(px["modes"]) == {"state", "1x84", "2x84"}
    assert quick["pixels_extra_step_time_1x84"] == px["modes"]["1x84"]["extra_step_time"]["median"]
    assert px["target_met"] == (px["extra_1x84"] <= px["target_extra_1x84"])


def test_summary_and_slope():
    s = summary([3.0, 1.0, 2.0])
    assert s == {"median": 2.0, "min": 1.0, "max": 3.0, "runs": 3}
    with pytest.raises(ValueError):
        summary([])
    n = np.array([16, 24, 32, 64])
    assert loglog_slope(n, 1e-6 * n**1.5) == pytest.approx(1.5)
    assert loglog_slope([16], [1.0]) is None


def test_json_written_atomically(tmp_path):
    p = tmp_path / "sub" / "r.json"
    write_json_atomic(p, {"a": np.float64(1.5), "b": float("nan"), "c": (1, 2)})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": None, "c": [1, 2]}
    assert [x.name for x in p.parent.iterdir()] == ["r.json"]  # no temp file left behind


def test_bad_runs_refused():
    with pytest.raises(SystemExit):
        bench.main(["--quick", "--runs", "0"])
    with pytest.raises(ValueError, match="runs"):
        bench.run(quick=True, runs=0)


def test_levers_block_is_an_interleaved_ratio_at_level_1(quick):
    """The defaults vs levers-on block: both sides played the same level-1 seeds; the ratio is of their CPU costs."""
    for fid in ("standard", "fast"):
        r = quick["levers"][fid]
        assert r["level"] == 1 and r["episodes"] == len(r["seeds"]) >= 1
        assert r["old_cpu_per_sim_s"] > 0 and r["new_cpu_per_sim_s"] > 0
        assert r["speedup"] == pytest.approx(r["old_cpu_per_sim_s"] / r["new_cpu_per_sim_s"])
        assert 0 <= r["old_successes"] <= r["episodes"]
        assert quick[f"speedup_levers_{fid}"] == r["speedup"]
        assert quick[f"knots_per_cpu_hour_L1_{fid}"] >= 0


def test_rigid_weaver_copy_keeps_the_scene_state_without_the_weavers_dofs():
    """The kinematic-weaver probe's model: same bodies where they were, no weaver joints, no actuators."""
    import gymnasium as gym
    import mujoco

    from knotenv.bench.rigid_weaver import rigid_weaver_copy

    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast", randomize=1)
    env.reset(seed=3)
    for _ in range(30):
        env.step(env.action_space.sample() * 0.3)
    sim = env.unwrapped.sim
    mujoco.mj_forward(sim.model, sim.data)
    m2, d2 = rigid_weaver_copy(sim)
    weaver_dofs = sum(1 for j in range(sim.model.njnt) if sim.model.joint(j).name.startswith("weaver/"))
    assert weaver_dofs > 0 and m2.nv == sim.model.nv - weaver_dofs and m2.nu == 0
    for g in range(m2.ngeom):  # every body, the weaver's included, where it was
        name = m2.geom(g).name
        if name:
            assert np.allclose(d2.geom_xpos[g], sim.data.geom_xpos[sim.model.geom(name).id], atol=1e-9), name
    env.close()


def test_core_scaling_refuses_an_empty_window():
    from knotenv.bench.cores import core_scaling

    with pytest.raises(ValueError, match="env_steps=0"):
        core_scaling("fast", 0, 1)
