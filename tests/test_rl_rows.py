"""The benchmark's RL rows end to end on tiny budgets: PPO with the reverse curriculum from demo states (train,
log, resume, evaluate from the standard reset) and PPO on a ladder rung through train.py (its results record).
The shared curriculum moves a start back when the demonstration's own actions verify from it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import knotenv  # noqa: F401
from knotenv.config import ConfigError
from knotenv.envs.curriculum import ReverseCurriculum
from knotenv.envs.demo_start import load_bank
from knotenv.learning import ladder
from knotenv.learning import reverse_curriculum as rc
from knotenv.learning.curriculum_log import curriculum_row, rolling_success
from tests.test_train import TINY, train_script

ROOT = Path(__file__).resolve().parents[1]
RC_CONFIG = ROOT / "configs" / "ppo_reverse_curriculum.yaml"
# two demos, 128 steps of PPO on tiny rollouts, one final episode from the standard reset
TINY_RC = {
    "run.total_timesteps": 128,
    "run.log_freq": 32,
    "run.checkpoint_freq": 64,
    "demos.count": 2,
    "ppo.n_steps": 32,
    "ppo.batch_size": 32,
    "ppo.n_epochs": 2,
    "ppo.net_arch": [16, 16],
    "final_eval.episodes": 1,
}


@pytest.fixture(scope="module")
def rc_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("rc") / "run"
    path = rc.train_reverse_curriculum(rc.resolve(RC_CONFIG, TINY_RC), run)
    return run, path


def test_the_reverse_curriculum_trains_logs_and_evaluates_from_the_standard_reset(rc_run):
    run, path = rc_run
    assert path == run / "model.zip" and path.is_file()
    for name in ("vecnormalize.pkl", "policy_meta.json", "env.yaml", "config.yaml", "demos.npz", "curriculum.png"):
        assert (run / name).is_file(), name
    assert yaml.safe_load((run / "env.yaml").read_text())["action.mode"] == "delta"
    cur = json.loads((run / "curriculum.json").read_text())
    steps = [r["timesteps"] for r in cur["rows"]]
    assert steps == sorted(steps) and steps[-1] >= 128
    assert len(cur["schedule"]["start"]) == len(load_bank(run / "demos.npz").meta["seeds"]) == 2
    ev = json.loads((run / "eval.json").read_text())
    assert ev["episodes"] == 1 and ev["seed"] == 10_000 and ev["randomize"] == 1
    assert "start.mode" not in (ev["config"] or {})  # the harness's standard reset, never a demo state
    assert ev["policies"][str(path)]["episodes"] == 1


def test_a_resumed_run_continues_its_steps_and_its_schedule(rc_run, tmp_path):
    run, _ = rc_run
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    cfg["run"]["total_timesteps"] = 192
    cfg["final_eval"]["episodes"] = 0
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    before = json.loads((run / "curriculum.json").read_text())
    rc.train_reverse_curriculum(run_dir=run, resume=True)
    after = json.loads((run / "curriculum.json").read_text())
    assert json.loads((run / "policy_meta.json").read_text())["num_timesteps"] >= 192
    assert after["rows"][: len(before["rows"])] == before["rows"]
    assert after["rows"][-1]["timesteps"] >= 192
    assert sum(after["schedule"]["episodes"]) > sum(before["schedule"]["episodes"])  # counted on, not afresh
    rec = rc.results_record(run)
    assert [s["started_at_steps"] for s in rec["segments"]] == [0, before["rows"][-1]["timesteps"]]
    assert rec["policy"]["episodes"] == 1 and rec["curriculum_reached"] == after["rows"][-1]
    assert rec["machine"]["git"]["commit"]


def _play_demo_actions(w: ReverseCurriculum, bank) -> bool:
    """One episode from the wrapper's start, replaying the demonstration's own actions; whether it verified."""
    _, info = w.reset()
    d, start = info["curriculum"]["demo"], info["curriculum"]["start_step"]
    rows = bank.rows_of(d)
    for i in rows[bank.arrays["step"][rows] >= start]:
        _, _, term, trunc, info = w.step(bank.arrays["action"][i])
        if term or trunc:
            break
    return bool(info["is_success"])


def test_the_shared_schedule_moves_a_start_back_on_success_from_either_sub_env(rc_run):
    run, _ = rc_run
    cfg = rc.resolve(run / "config.yaml", {"curriculum": {"threshold": 1.0, "window": 2, "step_size": 3}})
    bank = load_bank(run / "demos.npz")
    venv, (w0, w1) = rc.make_curriculum_envs(cfg, run / "demos.npz", seed=0)
    first = list(w0.start)
    assert w1.start is w0.start
    assert _play_demo_actions(w0, bank) and _play_demo_actions(w1, bank)  # balanced: one episode per demo
    assert w0.start == first  # a window of 2 per start: not full yet
    assert _play_demo_actions(w1, bank) and _play_demo_actions(w0, bank)
    assert w0.start == [s - 3 for s in first] == w1.start
    assert curriculum_row(w0, 0, [True])["mean_steps_from_end"] == cfg.curriculum.start_back + 3
    # without the shared schedule each sub-env's window fills half as fast: no move after the same 4 episodes
    alone = [ReverseCurriculum(e.env.env, cfg.curriculum, seed=0) for e in venv.envs]
    for _ in range(2):
        for w in alone:
            assert _play_demo_actions(w, bank)
    assert all(w.start == first for w in alone)
    venv.close()


def test_the_plotted_success_rate_covers_the_last_episodes_not_the_last_row():
    rows = [{"success_rate_recent_episodes": r, "recent_episodes": n} for r, n in ((1.0, 10), (0.0, 40), (0.5, 20))]
    rows.append({"success_rate_recent_episodes": None, "recent_episodes": 0})  # a row logged with no episode ended
    assert rolling_success(rows, episodes=50) == [1.0, 10 / 50, 10 / 60, 10 / 60]
    assert rolling_success(rows, episodes=1) == [1.0, 0.0, 0.5, 0.5]


def test_bad_reverse_curriculum_configs_are_refused():
    with pytest.raises(ConfigError, match=r"curriculum.threshold=2.0 is out of range"):
        rc.resolve(RC_CONFIG, {"curriculum.threshold": 2.0})
    with pytest.raises(ConfigError, match="run.knot='reef' is not allowed"):
        rc.resolve(RC_CONFIG, {"run.knot": "reef"})
    with pytest.raises(ConfigError, match="env.start.mode must stay 'reset'"):
        rc.resolve(RC_CONFIG, {"env.start.mode": "demo"})
    with pytest.raises(ConfigError, match="unknown config key 'ppo.nope'"):
        rc.resolve(RC_CONFIG, {"ppo.nope": 1})


def test_a_ladder_rung_trains_through_train_py_into_a_results_record(tmp_path):
    run = tmp_path / "rung"
    # train.py's tiny budget (the rung's config is fast and 2 envs already), shorter, with two final episodes
    tiny = {**TINY, "train.total_timesteps": 64, "eval.freq": 32, "checkpoint.freq": 0, "final_eval.episodes": 2}
    argv = ["--config", str(ladder.config_path("wrap_first")), "--run-dir", str(run)]
    assert train_script.main(argv + [f"{k}={v}" for k, v in tiny.items()]) == 0
    rec = ladder.write_results(run, "wrap_first", tmp_path / "rec.json")
    rec = json.loads(rec.read_text())
    assert rec["env_id"] == "knotenv/SymmetricKnot-WrapFirst-v0" and rec["reward_mode"] == "dense"
    p = rec["policy"]
    assert p["episodes"] == 2 and 0.0 <= p["ci95"][0] <= p["success_rate"] <= p["ci95"][1] <= 1.0
    assert list(rec["baseline"]) == ["scripted-symmetric"]
    assert rec["learning_curve"][0]["timesteps"] == 0 and rec["learning_curve"][-1]["timesteps"] >= 32
    assert set(rec["machine"]["git"]) == {"commit", "dirty"}


def test_every_rung_with_a_target_has_a_config_and_others_are_refused():
    for rung in ladder.RUNGS:
        assert ladder.config_path(rung).is_file()
    with pytest.raises(ValueError, match="has no training config"):
        ladder.config_path("tails_out")
    with pytest.raises(ValueError, match="is not a stage of this knot"):
        ladder.config_path("wrap_third")
    np.testing.assert_equal(ladder.learning_curve(ROOT / "no-such-run"), [])
