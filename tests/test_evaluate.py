"""Evaluation harness, figures and policy loader.

Short episodes (``fidelity="fast"``, ``task.time_limit`` at its 0.5 s minimum) wherever the
outcome does not need a real knot; one end-to-end run ties the scripted symmetric knot.
"""

from __future__ import annotations

import io
import json
import math
import sys
from statistics import NormalDist

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from rich.console import Console

import knotenv.cli.evaluate as cli
import knotenv.eval.harness as ev
from knotenv.eval.episode import run_episode
from knotenv.eval.stats import summarize, wilson_interval
from knotenv.policies.loading import builtin_names, load_policy
from tests.knot_poses import LOOSE_16

ENV = "knotenv/SymmetricKnot-v0"
SHORT = {"task.time_limit": 0.5}
REQUIRED = (
    "success_rate",
    "ci95",
    "episodes",
    "knot_time_mean",
    "class_counts",
    "holds_rate",
    "knot_time_p90",
    "wall_time_per_knot",
    "wall_time_per_episode",
    "failure_reasons",
    "successes",
)


def quiet():
    return Console(file=io.StringIO(), width=200)


class ZeroPolicy:
    """Always the mid-range action; counts resets so the harness's calls can be checked."""

    name = "zeros"

    def __init__(self):
        self.resets = 0

    def reset(self):
        self.resets += 1

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(12, dtype=np.float32), state


# ---------------------------------------------------------------------- Wilson interval
def expected_wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson bounds in the count form (k + z²/2 ± z·sqrt(k(n-k)/n + z²/4)) / (n + z²)."""
    z = NormalDist().inv_cdf(0.975)
    half = z * math.sqrt(k * (n - k) / n + z * z / 4)
    return (k + z * z / 2 - half) / (n + z * z), (k + z * z / 2 + half) / (n + z * z)


@pytest.mark.parametrize("k,n", [(0, 10), (10, 10), (5, 10), (1, 3), (19, 20), (0, 1)])
def test_wilson_matches_formula_and_contains_estimate(k, n):
    lo, hi = wilson_interval(k, n)
    elo, ehi = expected_wilson(k, n)
    assert lo == pytest.approx(max(0.0, elo), abs=1e-12)
    assert hi == pytest.approx(min(1.0, ehi), abs=1e-12)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_edge_cases():
    z2 = NormalDist().inv_cdf(0.975) ** 2
    assert wilson_interval(0, 10) == pytest.approx((0.0, z2 / (10 + z2)))
    assert wilson_interval(10, 10) == pytest.approx((10 / (10 + z2), 1.0))
    lo, hi = wilson_interval(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)  # textbook value for 5/10
    for bad in [(1, 0), (-1, 5), (6, 5)]:
        with pytest.raises(ValueError):
            wilson_interval(*bad)


def test_summarize_counts_hand_made_records():
    def rec(success, cls, holds, kt, wall, reason, gap=None):
        return {
            "success": success,
            "knot_class": cls,
            "holds": holds,
            "knot_time": kt,
            "knot_gap": gap,
            "sim_time": 2.0,
            "wall_time": wall,
            "failure_reason": reason,
            "return": 1.0,
        }

    eps = [
        rec(True, "symmetric", True, 1.0, 2.0, None, 0.1e-3),
        rec(False, "symmetric", False, 2.0, 3.0, "pull test", 0.5e-3),
        rec(False, "none", None, None, 1.0, "time limit", 2e-3),  # no knot formed: its gap is not a knot's
        rec(True, "symmetric", True, 3.0, 2.0, None, 0.2e-3),
    ]
    f = summarize(eps)
    assert f["episodes"] == 4 and f["successes"] == 2 and f["success_rate"] == 0.5
    assert f["ci95"] == list(wilson_interval(2, 4))
    assert f["class_counts"] == {"none": 1, "symmetric": 3}
    assert f["holds_rate"] == 0.5
    assert f["knot_time_mean"] == pytest.approx(2.0)
    assert f["knot_time_p90"] == pytest.approx(2.8)  # linear interpolation: 2 + 0.8 * (3 - 2)
    assert f["wall_time_per_knot"] == pytest.approx(8.0 / 2)
    assert f["wall_time_per_episode"] == pytest.approx(8.0 / 4)
    assert f["failure_reasons"] == {"pull test": 1, "time limit": 1}
    assert f["knot_gap_median"] == pytest.approx(0.2e-3) and f["knot_gap_measured"] == 3
    none = summarize([rec(False, "none", None, None, 1.0, "time limit")])
    assert none["knot_time_mean"] is None and none["knot_time_p90"] is None and none["wall_time_per_knot"] is None
    assert none["knot_gap_median"] is None and none["knot_gap_measured"] == 0


# ---------------------------------------------------------------------- harness on known outcomes
def test_random_policy_ties_no_knot_and_reasons_are_counted():
    f = ev.evaluate_policy("random", ENV, episodes=3, seed=5, fidelity="fast", config=SHORT, progress=False)
    assert f["successes"] == 0 and f["success_rate"] == 0.0
    assert f["ci95"][0] == 0.0 and 0.0 < f["ci95"][1] < 1.0
    assert f["class_counts"].get("symmetric", 0) == 0 and f["holds_rate"] == 0.0
    assert sum(f["failure_reasons"].values()) == 3
    assert sum(f["class_counts"].values()) == 3
    assert [e["seed"] for e in f["per_episode"]] == [5, 6, 7]
    assert f["knot_time_mean"] is None and f["wall_time_per_knot"] is None


def test_fake_zero_policy_object():
    pol = ZeroPolicy()
    f = ev.evaluate_policy(pol, ENV, episodes=2, seed=0, fidelity="fast", config=SHORT, progress=False)
    assert pol.resets == 2
    assert f["successes"] == 0 and f["success_rate"] == 0.0
    assert sum(f["failure_reasons"].values()) == 2
    assert all(e["failure_reason"] for e in f["per_episode"])
    assert all(e["sim_time"] <= 0.5 + 1e-9 for e in f["per_episode"])


def test_run_episode_hooks_see_every_step():
    env = gym.make(ENV, fidelity="fast", config=SHORT)
    calls = {"reset": 0, "step": 0}

    class Hook:
        def on_reset(self, e, obs, info, policy):
            assert e is env and obs.shape == env.observation_space.shape
            calls["reset"] += 1

        def on_step(self, e, obs, action, reward, info, policy):
            assert "knot_class" in info and isinstance(policy, ZeroPolicy)
            calls["step"] += 1

    r = run_episode(env, ZeroPolicy(), 3, hooks=[Hook()]).record()
    env.close()
    assert calls == {"reset": 1, "step": r["steps"]} and r["steps"] > 0
    assert set(r) >= {
        "success",
        "knot_class",
        "holds",
        "knot_time",
        "sim_time",
        "wall_time",
        "failure_reason",
        "return",
    }


def test_side_by_side_report_json_and_table(tmp_path):
    out = tmp_path / "sub" / "eval.json"
    console = quiet()
    rep = ev.evaluate(
        ["random", "scripted-symmetric"],
        ENV,
        episodes=1,
        seed=0,
        randomize=0,
        fidelity="fast",
        config=SHORT,
        json_out=out,
        progress=False,
        console=console,
    )
    assert list(rep["policies"]) == ["random", "scripted-symmetric"]
    data = json.loads(out.read_text())
    assert list(data["policies"]) == ["random", "scripted-symmetric"]
    for figs in data["policies"].values():
        assert set(REQUIRED) <= set(figs)
        assert figs["episodes"] == 1
    assert data["command"].startswith("python -m knotenv.cli.evaluate")
    assert "--policy random --policy scripted-symmetric" in data["command"]
    assert "task.time_limit=0.5" in data["command"]
    assert {"cpu_model", "cpu_count", "python", "versions"} <= set(data["machine"])
    assert data["machine"]["versions"]["mujoco"] == mujoco.__version__
    assert (data["env"], data["randomize"], data["fidelity"], data["episodes"], data["seed"]) == (ENV, 0, "fast", 1, 0)
    text = console.file.getvalue()
    assert "random" in text and "scripted-symmetric" in text and "success rate" in text
    assert not [p for p in out.parent.iterdir() if p.name != "eval.json"]  # no temp file left behind


# ---------------------------------------------------------------------- bad input
@pytest.fixture
def no_episodes(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("an episode ran despite bad input")

    monkeypatch.setattr(ev, "run_episode", boom)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"episodes": 0}, "episodes"),
        ({"randomize": 99}, "randomize"),
        ({"fidelity": "ultra"}, "fidelity"),
        ({"specs": ["nope"]}, "scripted-symmetric"),
        ({"specs": ["missing_model.zip"]}, "no such file"),
        ({"specs": ["random", "random"]}, "distinct"),
        ({"env_id": "knotenv/Nope-v0"}, "knotenv/SymmetricKnot-v0"),
        ({"config": {"task.time_limit": 1000.0}}, "task.time_limit"),
        ({"rerun": "out.txt"}, "rrd"),
        ({"rerun": "out.rrd", "rerun_episodes": 0}, "rerun_episodes"),
    ],
)
def test_bad_input_raises_before_any_episode(no_episodes, kwargs, match):
    args = {
        "specs": ["scripted-symmetric"],
        "env_id": ENV,
        "episodes": 1,
        "seed": 0,
        "randomize": 0,
        "fidelity": "fast",
        "progress": False,
        "console": quiet(),
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ev.evaluate(**args)


def test_cli_bad_input_exits_with_message(no_episodes, capsys):
    assert cli.main(["--policy", "nope", "--no-progress"]) == 2
    assert "scripted-symmetric" in capsys.readouterr().err
    assert cli.main(["--episodes", "0", "--no-progress"]) == 2
    assert cli.main(["--no-progress", "warp.no_such_field=1"]) == 2


def test_load_policy_unknown_spec_names_allowed_values():
    env = gym.make(ENV, fidelity="fast")
    with pytest.raises(ValueError, match="scripted-asymmetric"):
        load_policy("ppo", env)
    for spec in builtin_names():
        assert load_policy(spec, env).name == spec
    env.close()


# ---------------------------------------------------------------------- rerun hook
class FakeRecorder:
    made: list = []

    def __init__(self, target, name):
        self.target, self.name = target, name
        self.resets = self.steps = 0
        self.closed = False
        FakeRecorder.made.append(self)

    def on_reset(self, env, obs, info, policy=None):
        self.resets += 1

    def on_step(self, env, obs, action, reward, info, policy):
        self.steps += 1

    def close(self):
        self.closed = True


def test_rerun_target_naming():
    assert ev.rerun_target("runs/out.rrd", 0, 1) == "runs/out.rrd"
    assert ev.rerun_target("runs/out.rrd", 3, 5) == "runs/out_ep3.rrd"
    assert ev.rerun_target("runs/out.rrd", 1, 2, "random") == "runs/out_random_ep1.rrd"
    assert ev.rerun_target("spawn", 2, 4) == "spawn" and ev.rerun_target("serve", 0, 1) == "serve"


def _recorded(specs, episodes, rerun, **kwargs):
    """Evaluate short fast episodes from seed 0, recording with :class:`FakeRecorder`."""
    kw = {"seed": 0, "fidelity": "fast", "config": SHORT, "progress": False, "console": quiet()}
    return ev.evaluate(specs, ENV, episodes=episodes, rerun=rerun, recorder_cls=FakeRecorder, **kw, **kwargs)


def test_rerun_records_first_k_episodes_with_fake_factory(tmp_path, monkeypatch):
    monkeypatch.setattr(ev, "_default_recorder_cls", lambda: pytest.fail("knotenv.viz must not be imported"))
    FakeRecorder.made = []
    target = str(tmp_path / "ep.rrd")
    rep = _recorded(["random"], 3, target, rerun_episodes=2)
    made = FakeRecorder.made
    assert [r.target for r in made] == [str(tmp_path / "ep_ep0.rrd"), str(tmp_path / "ep_ep1.rrd")]
    assert all(r.closed and r.resets == 1 for r in made)
    assert [r.steps for r in made] == [e["steps"] for e in rep["policies"]["random"]["per_episode"][:2]]

    FakeRecorder.made = []
    _recorded(["random"], 1, target)
    assert [r.target for r in FakeRecorder.made] == [target]


def test_rerun_live_target_uses_one_recorder_and_policies_get_own_files(tmp_path):
    FakeRecorder.made = []
    _recorded(["random", "scripted-symmetric"], 2, "serve")
    assert len(FakeRecorder.made) == 1
    rec = FakeRecorder.made[0]
    assert rec.target == "serve" and rec.resets == 4 and rec.closed

    FakeRecorder.made = []
    target = str(tmp_path / "x.rrd")
    _recorded(["random", "scripted-symmetric"], 2, target, rerun_episodes=1)
    assert [r.target for r in FakeRecorder.made] == [
        str(tmp_path / "x_random.rrd"),
        str(tmp_path / "x_scripted-symmetric.rrd"),
    ]


def test_viz_is_imported_only_for_rerun(monkeypatch):
    monkeypatch.setitem(sys.modules, "knotenv.viz", None)  # any import of it now raises ImportError
    ev.evaluate(["random"], ENV, episodes=1, seed=0, fidelity="fast", config=SHORT, progress=False, console=quiet())
    monkeypatch.setattr(ev, "run_episode", lambda *a, **k: pytest.fail("episode ran without a recorder"))
    with pytest.raises(ImportError):
        ev.evaluate(
            ["random"],
            ENV,
            episodes=1,
            seed=0,
            fidelity="fast",
            config=SHORT,
            rerun="spawn",
            progress=False,
            console=quiet(),
        )


# ---------------------------------------------------------------------- SB3 checkpoints
@pytest.fixture(scope="module")
def sb3_env():
    import torch

    torch.set_num_threads(1)
    env = gym.make(ENV, fidelity="fast")
    yield env
    env.close()


def _spaces_env(env):
    from knotenv.policies.loading import _SpacesEnv

    return _SpacesEnv(env.observation_space, env.action_space)


def test_load_ppo_with_vecnormalize_and_residual(tmp_path, sb3_env):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from knotenv.policies.scripted import SymmetricKnotPolicy

    env = sb3_env
    model = PPO("MlpPolicy", _spaces_env(env), n_steps=8, batch_size=8, seed=0, device="cpu")
    model.save(tmp_path / "model.zip")
    norm = VecNormalize(DummyVecEnv([lambda: _spaces_env(env)]), norm_reward=False, clip_obs=5.0)
    rng = np.random.default_rng(0)
    norm.obs_rms.mean = rng.normal(size=env.observation_space.shape)
    norm.obs_rms.var = rng.uniform(0.5, 4.0, size=env.observation_space.shape)
    norm.save(str(tmp_path / "vecnormalize.pkl"))

    obs, _ = env.reset(seed=0)
    x = np.clip((obs - norm.obs_rms.mean) / np.sqrt(norm.obs_rms.var + norm.epsilon), -5.0, 5.0).astype(np.float32)
    want, _ = model.predict(x, deterministic=True)

    pol = load_policy(str(tmp_path / "model.zip"), env)
    assert pol.name == str(tmp_path / "model.zip")
    got, _ = pol.predict(obs, deterministic=True)
    np.testing.assert_allclose(got, want, atol=1e-6)
    raw, _ = model.predict(obs, deterministic=True)
    assert not np.allclose(raw, want)  # the normalization made a difference, so the check above can fail

    (tmp_path / "policy_meta.json").write_text(json.dumps({"residual": {"base": "scripted-symmetric", "scale": 0.2}}))
    pol = load_policy(str(tmp_path / "model.zip"), env)
    pol.reset()
    base, _ = SymmetricKnotPolicy(env).predict(obs)
    got, _ = pol.predict(obs, deterministic=True)
    np.testing.assert_allclose(got, np.clip(base + 0.2 * want, -1, 1), atol=1e-6)


def test_load_sac_falls_back_and_bad_meta_is_rejected(tmp_path, sb3_env):
    from stable_baselines3 import SAC

    env = sb3_env
    SAC("MlpPolicy", _spaces_env(env), buffer_size=16, learning_starts=0, seed=0, device="cpu").save(
        tmp_path / "sac.zip"
    )
    pol = load_policy(str(tmp_path / "sac.zip"), env)
    assert isinstance(pol.model, SAC)
    obs, _ = env.reset(seed=0)
    a, _ = pol.predict(obs)
    assert a.shape == (12,) and np.all(np.abs(a) <= 1.0)
    (tmp_path / "sac_policy_meta.json").write_text(json.dumps({"residual": {"base": "nope", "scale": 0.1}}))
    with pytest.raises(ValueError, match="residual base"):
        load_policy(str(tmp_path / "sac.zip"), env)


# ---------------------------------------------------------------------- end to end
def test_scripted_symmetric_end_to_end():
    f = ev.evaluate_policy("scripted-symmetric", ENV, episodes=1, seed=0, randomize=0, fidelity="fast", progress=False)
    assert f["success_rate"] == 1.0 and f["successes"] == 1 and f["holds_rate"] == 1.0
    assert not f["failure_reasons"]
    ep = f["per_episode"][0]
    assert 0.0 < f["knot_time_mean"] < ep["sim_time"]
    assert f["knot_gap_measured"] == 1 and ep["knot_gap"] == f["knot_gap_median"] <= 0.3e-3


def test_a_loose_knot_is_reported_as_too_loose_end_to_end():
    """On a 16-segment chain at the 0.2 ms step the knot holds both pulls but does not seat: the harness must
    say exactly that."""
    f = ev.evaluate_policy("scripted-symmetric", ENV, 1, 0, fidelity="fast", config=LOOSE_16, progress=False)
    assert f["success_rate"] == 0.0 and f["successes"] == 0
    assert f["holds_rate"] == 1.0
    [reason] = f["failure_reasons"]
    assert reason.startswith("knot too loose: gap"), reason
    ep = f["per_episode"][0]
    assert 0.0 < f["knot_time_mean"] < ep["sim_time"]
    # the record carries the gap the reason names, and the summary's median is that one knot's gap
    assert f["knot_gap_measured"] == 1 and ep["knot_gap"] == f["knot_gap_median"] > 0.3e-3
    assert reason == f"knot too loose: gap {1e3 * ep['knot_gap']:.2f} mm > 0.30 mm"


# ---------------------------------------------------------------------- executors picked by name
def test_ray_hands_the_episodes_to_the_executor_registered_under_that_name(monkeypatch):
    """The harness never imports Ray's module: it asks the registry for the executor called ``ray``."""
    from knotenv.eval import executors

    calls = []

    def run(specs, env_id, episodes, seed, randomize, fidelity, config, *, address, workers, progress):
        calls.append((list(specs), address, workers))
        figures = {s: ev.evaluate_policy(s, env_id, episodes, seed, randomize, fidelity, config, False) for s in specs}
        return figures, {"workers": workers, "retried_episodes": 0}

    def check(address):
        if address == "nowhere":
            raise ValueError("ray address 'nowhere' is not allowed")

    monkeypatch.setattr(executors, "_REGISTRY", {})
    executors.register_executor(executors.Executor("ray", check, run))
    kw = {"episodes": 2, "seed": 4, "fidelity": "fast", "config": SHORT, "progress": False, "console": quiet()}
    elsewhere = ev.evaluate(["random"], ENV, ray="somewhere:1", workers=3, **kw)
    assert calls == [(["random"], "somewhere:1", 3)]
    here = ev.evaluate(["random"], ENV, **kw)
    strip = [{k: v for k, v in r.items() if k != "wall_time"} for r in here["policies"]["random"]["per_episode"]]
    assert strip == [
        {k: v for k, v in r.items() if k != "wall_time"} for r in elsewhere["policies"]["random"]["per_episode"]
    ]
    with pytest.raises(ValueError, match="'nowhere' is not allowed"):
        ev.evaluate(["random"], ENV, ray="nowhere", **kw)
    assert len(calls) == 1  # the address was refused before any episode


def test_an_unknown_executor_is_refused_with_the_known_names(monkeypatch):
    from knotenv.eval import executors

    with pytest.raises(ValueError, match=r"no evaluation executor 'carrier-pigeon' \(known: \[.*'ray'.*\]\)"):
        executors.get_executor("carrier-pigeon")


def test_the_ray_executor_is_found_through_its_entry_point():
    """pyproject.toml declares it; loading the entry point imports knotenv.distributed.ray_eval, which registers it."""
    from importlib.metadata import entry_points

    from knotenv.eval.executors import GROUP, get_executor

    (ep,) = entry_points(group=GROUP, name="ray")
    assert ep.value == "knotenv.distributed.ray_eval:EXECUTOR"
    assert get_executor("ray") is ep.load()
