"""The harness on Ray workers: same per-episode results as serial, dead workers retried, same JSON schema.

A local Ray runtime with 2 CPUs is started once for the module and shut down after it. Episodes are
short (fast fidelity, 0.5 s of sim time) except in the slow 20-episode check.
"""

from __future__ import annotations

import io
import json

import pytest
from rich.console import Console

import knotenv.cli.evaluate as cli
import knotenv.eval.harness as ev

ENV = "knotenv/SymmetricKnot-v0"
SHORT = {"task.time_limit": 0.5}
SPECS = ["scripted-symmetric", "random"]


def quiet():
    return Console(file=io.StringIO(), width=200)


def strip(per_episode):
    """The per-episode records without the one field that measures the machine, not the episode."""
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in per_episode]


@pytest.fixture(scope="module")
def serial():
    return ev.evaluate(
        SPECS, ENV, episodes=4, seed=3, randomize=2, fidelity="fast", config=SHORT, progress=False, console=quiet()
    )


def test_random_policy_episode_does_not_depend_on_earlier_episodes():
    """Seed 6 gives the same random-policy episode whether it runs first or after seed 5."""
    import gymnasium as gym

    from knotenv.policies.loading import load_policy

    kw = {"randomize": 2, "fidelity": "fast", "config": SHORT}
    two = ev.evaluate_policy("random", ENV, episodes=2, seed=5, progress=False, **kw)["per_episode"]
    env = gym.make(ENV, **kw)
    try:
        one = ev.run_episode(env, load_policy("random", env, 5), 6).record()
    finally:
        env.close()
    assert strip(two[1:]) == strip([one])


def test_cli_ray_matches_serial_and_keeps_schema(ray_local, serial, tmp_path, capsys):
    out = tmp_path / "ray.json"
    argv = ["--episodes", "4", "--seed", "3", "--randomize", "2", "--fidelity", "fast", "--json", str(out)]
    argv += [x for s in SPECS for x in ("--policy", s)] + ["task.time_limit=0.5", "--no-progress"]
    assert cli.main(argv + ["--ray", "--workers", "2"]) == 0
    assert "ray: 2 workers, 0 episodes retried" in capsys.readouterr().out
    rep = json.loads(out.read_text())
    assert set(rep) == set(serial)
    for s in SPECS:
        assert set(rep["policies"][s]) == set(serial["policies"][s])
        assert strip(rep["policies"][s]["per_episode"]) == strip(serial["policies"][s]["per_episode"])
        assert rep["policies"][s]["success_rate"] == serial["policies"][s]["success_rate"]
    # the episodes differ from each other (randomize=2), so equality above is not trivially true
    assert len({r["return"] for r in rep["policies"]["random"]["per_episode"]}) == 4


def test_killed_worker_episode_is_retried_once_on_another_worker(ray_local, serial):
    """ray.kill one worker right after it got episode 1, and make episode 2's first worker die at its first step."""
    from knotenv.distributed.ray_eval import run_policies

    killed = []

    def on_dispatch(actor, spec, i, attempt):
        if spec == "scripted-symmetric" and i == 1 and attempt == 1:
            killed.append(actor)
            ray_local.kill(actor)

    results, info = run_policies(
        SPECS,
        ENV,
        4,
        3,
        2,
        "fast",
        SHORT,
        workers=2,
        progress=False,
        on_dispatch=on_dispatch,
        die_at={("random", 2): 1},  # at its first step: random episodes may end (unstable) within a few steps
    )
    assert len(killed) == 1
    assert info["retried_episodes"] == 2
    assert len(set(info["worker_pids"])) == 4  # two replacements started
    for s in SPECS:
        recs = results[s]["per_episode"]
        assert [r["seed"] for r in recs] == [3, 4, 5, 6]  # none lost, none twice
        assert strip(recs) == strip(serial["policies"][s]["per_episode"])
        assert results[s]["episodes"] == 4


def test_worker_that_always_dies_stops_the_run(ray_local):
    from knotenv.distributed import ray_eval

    with pytest.raises(RuntimeError, match="episode 0 .*died 2 times"):
        ray_eval.run_policies(
            ["random"],
            ENV,
            1,
            0,
            0,
            "fast",
            SHORT,
            workers=1,
            progress=False,
            max_attempts=2,
            on_dispatch=lambda actor, *a: ray_local.kill(actor),
        )


def test_more_workers_than_cluster_cpus_is_refused(ray_local):
    from knotenv.distributed.ray_eval import run_policies

    with pytest.raises(ValueError, match="3 Ray actors of 1 CPU each do not fit the cluster's 2 CPUs"):
        run_policies(["random"], ENV, 4, 0, 0, "fast", SHORT, workers=3, progress=False)


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--workers", "2"], "--workers needs --ray"),
        (["--ray", "nohost", "--workers", "2"], "ray address 'nohost' is not allowed"),
        (["--ray", "local", "--workers", "0"], "workers=0 is not allowed"),
        (["--ray", "local", "--rerun", "x.rrd"], "not available with ray"),
    ],
)
def test_bad_ray_arguments_fail_before_any_episode(argv, msg, capsys):
    assert cli.main(["--episodes", "1", *argv]) == 2
    assert msg in capsys.readouterr().err


@pytest.mark.slow
def test_twenty_episodes_on_two_workers_match_serial(ray_local):
    """The issue's target: 20 full-length episodes at randomize 2, fast fidelity, 2 workers."""
    kw = {"episodes": 20, "seed": 0, "randomize": 2, "fidelity": "fast", "progress": False, "console": quiet()}
    serial = ev.evaluate(["scripted-symmetric"], ENV, **kw)
    dist = ev.evaluate(["scripted-symmetric"], ENV, ray="local", workers=2, **kw)
    a, b = serial["policies"]["scripted-symmetric"], dist["policies"]["scripted-symmetric"]
    assert strip(a["per_episode"]) == strip(b["per_episode"])
    assert a["successes"] == b["successes"]
