"""Ray Tune sweeps: trials are run folders, the objective is the harness's success rate, best config written.

The end-to-end sweep (2 trials of 64 steps, 1 short final-eval episode each) starts and shuts down its own
local Ray runtime with 2 CPUs. The config checks need no Ray.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from knotenv.cli.sweep import load_sweep, main, rank
from knotenv.config import ConfigError
from knotenv.training.config import resolve

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "train.total_timesteps": 64,
    "train.n_envs": 2,
    "train.progress_bar": False,
    "train.verbose": 0,
    "ppo.n_steps": 32,
    "ppo.batch_size": 32,
    "ppo.n_epochs": 1,
    "ppo.net_arch": [16, 16],
    "eval.freq": 0,
    "checkpoint.freq": 0,
    "final_eval.episodes": 1,
    "final_eval.fidelity": "fast",
    "final_eval.transfer": False,
    "final_eval.baseline": "none",
    "env.task.time_limit": 0.5,
}
SEARCH = {
    "residual.scale": {"uniform": [0.05, 0.4]},
    "ppo.learning_rate": {"loguniform": [1e-4, 1e-3]},
    "ppo.ent_coef": {"choice": [0.0, 0.01]},
}


def write(tmp_path, sweep=None, overrides=None, search=None) -> Path:
    data = {
        "sweep": {
            "base": [str(ROOT / "configs" / "ppo_residual_async.yaml")],
            "trials": 2,
            "max_concurrent": 2,
            **(sweep or {}),
        },
        "overrides": TINY if overrides is None else overrides,
        "search": SEARCH if search is None else search,
    }
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_shipped_sweep_config_resolves():
    sc = load_sweep(ROOT / "configs" / "sweep_residual.yaml")
    assert sc.sweep.trials == 4 and sc.overrides["train.total_timesteps"] == 4096
    assert sc.overrides["final_eval.workers"] == 0  # the base (the main job) has 2; a trial has no room for them
    assert sc.overrides["final_eval.baseline_during_training"] is False  # the main job's is on
    assert set(sc.search) == {"residual.scale", "ppo.learning_rate", "ppo.ent_coef"}


@pytest.mark.parametrize(
    "kw,words",
    [
        ({"search": {"residual.scale": {"uniform": [0.5, 0.1]}}}, "lo < hi"),
        ({"search": {"residual.scale": {"uniform": [0.1, 1.5]}}}, "residual.scale"),  # 1.5 is out of its range
        ({"search": {"ppo.learning_rate": {"loguniform": [0.0, 1e-3]}}}, "0 < lo < hi"),
        ({"search": {"ppo.lr": {"choice": [1e-3]}}}, "ppo.lr"),
        ({"search": {"ppo.ent_coef": {"normal": [0, 1]}}}, "uniform"),
        ({"search": {}}, "search is empty"),
        ({"overrides": {**TINY, "ppo.ent_coef": 0.0}}, "both searched and overridden"),
        ({"overrides": {**TINY, "final_eval.workers": 2}}, "final_eval.workers must be 0 in a sweep"),
        (
            {"overrides": {**TINY, "final_eval.baseline_during_training": True}},
            "final_eval.baseline_during_training must be false in a sweep",
        ),
        ({"sweep": {"trials": 0}}, "sweep.trials"),
        ({"sweep": {"address": "nohost"}}, "sweep.address"),
        ({"sweep": {"base": ["nope.yaml"]}}, "nope.yaml"),
    ],
)
def test_bad_sweep_config_refused_before_any_trial(tmp_path, capsys, kw, words):
    path = write(tmp_path, **kw)
    with pytest.raises(ConfigError, match=words.replace(".", r"\.").replace("(", r"\(")):
        load_sweep(path)
    assert main(["--config", str(path), "--out-dir", str(tmp_path / "out")]) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_rank_breaks_ties_by_return_then_order():
    t = [
        {"index": 0, "success_rate": 0.5, "return_mean": 1.0},
        {"index": 1, "success_rate": 0.5, "return_mean": 2.0},
        {"index": 2, "success_rate": 0.7, "return_mean": 0.0},
        {"index": 3, "success_rate": None, "return_mean": None},  # failed trial
        {"index": 4, "success_rate": 0.5, "return_mean": 2.0},
    ]
    assert [x["index"] for x in rank(t)] == [2, 1, 4, 0]


def test_sweep_trials_are_run_folders_and_best_config_is_written(tmp_path, capsys):
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = tmp_path / "sw"
        assert main(["--config", str(write(tmp_path)), "--out-dir", str(out)]) == 0
    finally:
        ray.shutdown()
    assert "best:" in capsys.readouterr().out
    summary = json.loads((out / "sweep.json").read_text())
    trials = summary["trials"]
    assert len(trials) == 2 and all(t["error"] is None for t in trials)
    assert trials[0]["params"] != trials[1]["params"]
    for t in trials:
        run = Path(t["run_dir"])
        assert run.parent == out / "trials"
        for name in ("config.yaml", "model.zip", "vecnormalize.pkl", "policy_meta.json", "eval.json", "run.json"):
            assert (run / name).is_file(), name
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        assert cfg["residual"]["scale"] == pytest.approx(t["params"]["residual.scale"])
        assert cfg["ppo"]["learning_rate"] == pytest.approx(t["params"]["ppo.learning_rate"])
        assert cfg["ppo"]["ent_coef"] == t["params"]["ppo.ent_coef"]
        assert cfg["train"]["total_timesteps"] == 64
        fig = json.loads((run / "eval.json").read_text())["policies"][str(run / "model.zip")]
        assert (t["success_rate"], t["episodes"], t["ci95"]) == (fig["success_rate"], 1, fig["ci95"])
    assert summary["best"] == rank(trials)[0]
    best = resolve(out / "best_config.yaml")
    assert best.residual.scale == pytest.approx(summary["best"]["params"]["residual.scale"])
    assert best.ppo.learning_rate == pytest.approx(summary["best"]["params"]["ppo.learning_rate"])
    assert not list(out.glob(".*.tmp*"))
