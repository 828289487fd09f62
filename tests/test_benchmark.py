"""The learning benchmark end to end on the smoke budget (every row trains and is evaluated; tiny)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from knotenv.benchmark.__main__ import main as bench_main
from knotenv.benchmark.table import aggregate, iqm_interval

ROWS = ["scripted", "bc-clean-1", "bc-clean-2", "bc-dart-1", "bc-dart-2", "residual-ppo"]


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    work = tmp_path_factory.mktemp("bench")
    assert bench_main(["--suite", "symmetric", "--budget", "smoke", "--work", str(work)]) == 0
    return work


def test_smoke_budget_trains_and_evaluates_every_row(smoke):
    report = json.loads((smoke / "benchmark_symmetric_smoke.json").read_text())
    assert [r["row"] for r in report["table"]] == ROWS
    assert report["machine"]["git"]["commit"] and "--budget smoke" in report["command"]
    for r in report["table"]:
        seeds = 1 if r["row"] == "scripted" else 3
        assert len(r["seeds"]) == seeds and r["episodes"] == 2 * seeds
        assert 0.0 <= r["ci95"][0] <= r["success_rate"] <= r["ci95"][1] <= 1.0
        assert ("iqm" in r) == (seeds >= 3)
        assert r["stage_mean"] is not None
    by = {r["row"]: r for r in report["table"]}
    assert by["bc-dart-2"]["env_steps"] == 2 * by["bc-dart-1"]["env_steps"]  # 2 demos of 50 steps, then 1
    assert by["residual-ppo"]["env_steps"] == 64
    md = (smoke / "benchmark_symmetric_smoke.md").read_text()
    assert all(f"| {name} |" in md for name in ROWS)


def test_resume_keeps_the_results_and_a_fresh_run_is_refused(smoke, capsys):
    files = sorted((smoke / "results").glob("*.json"))
    stamps = [f.stat().st_mtime_ns for f in files]
    assert bench_main(["--budget", "smoke", "--work", str(smoke), "--resume"]) == 0
    assert [f.stat().st_mtime_ns for f in files] == stamps  # nothing trained or evaluated again
    assert bench_main(["--budget", "smoke", "--work", str(smoke)]) == 2
    assert "--resume" in capsys.readouterr().err


def test_table_rebuilt_from_results(smoke, tmp_path):
    before = json.loads((smoke / "benchmark_symmetric_smoke.json").read_text())["table"]
    assert bench_main(["--budget", "smoke", "--work", str(smoke), "--out", str(smoke), "--from-results"]) == 0
    assert json.loads((smoke / "benchmark_symmetric_smoke.json").read_text())["table"] == before
    assert bench_main(["--budget", "smoke", "--out", str(tmp_path), "--from-results"]) == 2


@pytest.mark.parametrize("argv, words", [(["--budget", "huge"], "budget"), (["--suite", "bowline"], "suite")])
def test_bad_arguments_are_refused(argv, words, capsys, tmp_path):
    assert bench_main([*argv, "--work", str(tmp_path)]) == 2
    assert words in capsys.readouterr().err


def test_iqm_and_pooled_wilson_interval():
    point, lo, hi = iqm_interval([0.0, 0.5, 0.6, 1.0])
    assert point == pytest.approx(0.55)  # the middle half's mean
    assert lo <= point <= hi
    assert iqm_interval([0.7, 0.7, 0.7]) == (pytest.approx(0.7), pytest.approx(0.7), pytest.approx(0.7))

    def run(seed, wins, n=10):
        eps = [{"success": i < wins, "stage": 6 if i < wins else 2, "knot_time": 2.0} for i in range(n)]
        return {"seed": seed, "env_steps": 100, "figures": {"success_rate": wins / n, "per_episode": eps}}

    row = aggregate("x", [run(0, 9), run(1, 10), run(2, 5)])
    assert (row["successes"], row["episodes"]) == (24, 30)
    assert row["ci95"][0] == pytest.approx(0.6271, abs=1e-3) and row["ci95"][1] == pytest.approx(0.9051, abs=1e-3)
    assert row["stage_mean"] == pytest.approx((24 * 6 + 6 * 2) / 30)
    assert not np.isnan(row["iqm"])


def test_budget_overrides_name_their_own_results():
    import argparse

    from knotenv.benchmark import budgets
    from knotenv.benchmark.__main__ import with_overrides

    ns = argparse.Namespace(randomize=2, fidelity="fast", demos="10,100", seeds=1, eval_episodes=None)
    b, tag = with_overrides(budgets.get("full"), ns)
    assert (b.randomize, b.fidelity, b.bc_demos, b.seeds, b.eval_episodes) == (2, "fast", (10, 100), (0,), 200)
    assert tag == "_L2_fast_demos10-100_seeds1"
    none = argparse.Namespace(randomize=None, fidelity=None, demos=None, seeds=None, eval_episodes=None)
    assert with_overrides(budgets.get("full"), none) == (budgets.get("full"), "")
    for bad in ({"demos": "ten"}, {"demos": "0"}, {"seeds": 0}, {"randomize": 7}, {"fidelity": "exact"}):
        with pytest.raises(ValueError):
            with_overrides(budgets.get("full"), argparse.Namespace(**{**vars(ns), **bad}))


def test_teacher_rows_only_where_the_observation_is_noisy():
    import dataclasses

    from knotenv.benchmark import budgets, rows

    full = budgets.get("full")
    names = [r.name for r in rows.suite_rows("symmetric", full)]
    assert not any(n.startswith("bc-teacher") for n in names)
    level3 = rows.suite_rows("symmetric", dataclasses.replace(full, randomize=3))
    teacher = [r for r in level3 if r.name.startswith("bc-teacher")]
    assert [r.demos for r in teacher] == list(full.bc_demos) and all(r.privileged and r.sigma > 0 for r in teacher)
    dagger = [r for r in level3 if r.name.startswith("bc-dagger")]
    assert [r.demos for r in dagger] == list(full.bc_demos) and all(r.privileged and r.dagger_rounds for r in dagger)
    assert not any(r.name.startswith("bc-dagger") for r in rows.suite_rows("symmetric", full))


def test_teacher_row_trains_a_history_student_at_level_3(tmp_path):
    import gymnasium as gym

    from knotenv.policies.loading import load_policy

    work = tmp_path / "l3"
    rows = "bc-teacher-1,bc-dagger-1"
    argv = ["--budget", "smoke", "--randomize", "3", "--rows", rows, "--seeds", "1", "--work", str(work)]
    assert bench_main(argv) == 0
    student = work / "bc-teacher-1_s0"
    assert json.loads((student / "policy_meta.json").read_text())["obs_history"] == 4
    teacher = json.loads((work / "results" / "bc-teacher-1_s0.json").read_text())
    dagger = json.loads((work / "results" / "bc-dagger-1_s0.json").read_text())
    assert len(dagger["dagger_student_successes"]) == 1 and dagger["dagger_steps"] > 0  # one round, one episode
    assert dagger["env_steps"] == teacher["env_steps"] + dagger["dagger_steps"]
    assert json.loads((work / "bc-dagger-1_s0" / "policy_meta.json").read_text())["demos"]["collections"] == 2
    with np.load(work / "demos" / "teacher_sigma0.02_s0_n2.npz") as z:
        assert z["clean_obs"].shape == z["obs"].shape and not np.array_equal(z["clean_obs"], z["obs"])
    env = gym.make("knotenv/SymmetricKnot-v0", randomize=3, fidelity="fast")
    policy = load_policy(str(student / "model.zip"), env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, episode_start=np.array([True]))
    assert policy.history.k == 4 and env.action_space.contains(action)
