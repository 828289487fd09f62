"""The final evaluation's baseline played during training (``final_eval.baseline_during_training``).

Unit: the harness takes precomputed figures in place of playing a policy; a failed background job says so
and hands nothing over. End to end: a tiny training run with the job on writes the same baseline figures
into ``eval.json`` as one with it off, where the final evaluation plays the baseline itself.
"""

from __future__ import annotations

import io
import json

import pytest
from rich.console import Console

import knotenv.eval.harness as ev
from knotenv.training.baseline_job import LOG, REPORT, BaselineJob
from tests.test_train import CONFIGS, TINY_BC, kv, train_script

SHORT = {"task.time_limit": 0.5}
SETTINGS = {"episodes": 1, "seed": 5, "randomize": 0, "fidelity": "fast", "config": SHORT}


def quiet():
    return Console(file=io.StringIO(), width=200)


def test_precomputed_figures_stand_in_for_playing_a_policy():
    played = ev.evaluate(["random", "scripted-symmetric"], progress=False, console=quiet(), **SETTINGS)
    fake = {**played["policies"]["random"], "success_rate": 0.123}
    report = ev.evaluate(
        ["random", "scripted-symmetric"], progress=False, console=quiet(), precomputed={"random": fake}, **SETTINGS
    )
    assert list(report["policies"]) == ["random", "scripted-symmetric"]  # the given order, not the played one
    assert report["policies"]["random"] is fake  # taken as given, not played again
    got, want = report["policies"]["scripted-symmetric"], played["policies"]["scripted-symmetric"]
    assert [r["return"] for r in got["per_episode"]] == [r["return"] for r in want["per_episode"]]


def test_precomputed_figures_for_a_policy_not_evaluated_are_refused():
    with pytest.raises(ValueError, match="not evaluated"):
        ev.evaluate(["random"], progress=False, console=quiet(), precomputed={"scripted-symmetric": {}}, **SETTINGS)


def test_failed_background_job_hands_nothing_over(tmp_path, capsys):
    job = BaselineJob(tmp_path, str(tmp_path / "missing.zip"), {**SETTINGS, "env_id": ev.DEFAULT_ENV})
    assert job.figures() is None
    assert "background evaluation failed: exit code 1" in capsys.readouterr().out
    assert "missing.zip" in (tmp_path / LOG).read_text()  # the child's error is in its log


def _episodes(run):
    fig = json.loads((run / "eval.json").read_text())["policies"]["scripted-symmetric"]
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in fig["per_episode"]]


def test_baseline_played_during_training_gives_the_final_evaluations_figures(tmp_path, capsys):
    runs = {}
    for on in (True, False):
        runs[on] = tmp_path / f"during_{on}"
        over = {**TINY_BC, "eval.freq": 0, "final_eval.episodes": 2, "final_eval.baseline_during_training": on}
        argv = ["--config", str(CONFIGS / "default.yaml"), "--run-dir", str(runs[on]), *kv(over)]
        assert train_script.main(argv) == 0
    assert "background evaluation failed" not in capsys.readouterr().out
    assert (runs[True] / REPORT).is_file() and not (runs[False] / REPORT).exists()
    assert _episodes(runs[True]) == _episodes(runs[False])
    report = json.loads((runs[True] / "eval.json").read_text())
    clone = str(runs[True] / "bc" / "model.zip")
    assert list(report["policies"]) == [str(runs[True] / "model.zip"), clone, "scripted-symmetric"]
