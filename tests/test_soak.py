"""The soak command (issue #15): its JSON, and that it catches crashes, non-finite values and penetration."""

import json

import numpy as np
import pytest

from knotenv.cli import soak
from knotenv.envs.knot import knot_task

ENV = "knotenv/SymmetricKnot-v0"


def test_cli_writes_the_report(tmp_path):
    out = tmp_path / "soak.json"
    argv = ["--steps", "40", "--levels", "0", "--fidelities", "fast", "--actions", "uniform", "walk"]
    rc = soak.main([*argv, "--max-steps", "20", "--json", str(out)])
    r = json.loads(out.read_text())
    assert rc == 0 and r["violations"] == []
    assert len(r["cells"]) == 4 and {(c["mode"], c["action"]) for c in r["cells"]} == {
        (m, a) for m in ("absolute", "delta") for a in ("uniform", "walk")
    }
    for c in r["cells"]:
        assert c["episodes"] >= 1 and 1 <= c["steps"] <= 20 * c["episodes"]
        lo, hi = c["unstable_ci95"]
        assert 0.0 <= lo <= c["unstable_rate"] <= hi <= 1.0
        assert c["crashes"] == 0 and c["nonfinite"] == 0
        assert 0.0 <= c["max_penetration_m"] < 2e-3 and 0.0 < c["max_yarn_speed_m_s"] < 100.0
    assert r["totals"]["episodes"] == sum(c["episodes"] for c in r["cells"])
    table = soak.markdown(r["cells"])
    assert table.count("\n") == 1 + len(r["cells"]) and "| fast | 0 | delta | walk |" in table
    # a limit that every real scene breaks makes the command fail
    assert soak.main([*argv, "--max-steps", "5", "--max-penetration", "1e-12", "--json", str(out)]) == 1
    assert any("penetration" in v for v in json.loads(out.read_text())["violations"])


class SinkYarn:
    """Fault injection: on the first step, sink the presented yarn's root body 3 mm into the fell."""

    def on_step(self, env, obs, action, reward, info, policy):
        u = knot_task(env)
        if u.sim.time > 1.5 * u.dt:
            return
        import mujoco

        m, d = u.sim.model, u.sim.data
        q = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "yarn/yarn_free")]
        d.qpos[q + 2] = u.cfg.fell.z_top - 3e-3
        mujoco.mj_forward(m, d)


class NanObs:
    def on_step(self, env, obs, action, reward, info, policy):
        obs[0] = np.nan


class Boom:
    def on_step(self, env, obs, action, reward, info, policy):
        raise RuntimeError("injected")


def cell(hooks, steps=3):
    return soak.soak_cell(ENV, "fast", 0, "delta", "walk", 1, None, extra_hooks=hooks, max_steps=steps)


def test_injected_penetration_is_reported():
    clean, sunk = cell([]), cell([SinkYarn()])
    assert clean["max_penetration_m"] < 0.5e-3
    assert sunk["max_penetration_m"] > 1e-3 and "fell" in sunk["max_penetration_pair"]
    assert soak.violations([sunk], max_penetration_m=1e-3) and not soak.violations([clean], max_penetration_m=1e-3)


def test_injected_nan_and_crash_are_counted():
    c = cell([NanObs()])
    assert c["nonfinite"] == 3 and any("non-finite" in v for v in soak.violations([c]))
    c = soak.soak_cell(ENV, "fast", 0, "delta", "walk", 2, None, extra_hooks=[Boom()], max_steps=3)
    assert c["crashes"] == 2 and c["episodes"] == 2 and "injected" in c["crash_messages"][0]
    assert soak.violations([c]) == ["fast/L0/delta/walk: 2 crashes"]


def test_soak_policies_are_seeded_per_episode_and_bounded():
    import gymnasium as gym

    env = gym.make(ENV, fidelity="fast", action_mode="delta")
    for kind in soak.ACTIONS:
        p = soak.SoakPolicy(env, kind)
        runs = []
        for _ in range(2):
            p.reset()
            p.seed_episode(7)
            runs.append(np.array([p.predict(None)[0] for _ in range(20)]))
        np.testing.assert_array_equal(runs[0], runs[1])
        assert np.all(np.abs(runs[0]) <= 1.0)
    assert set(np.unique(soak.SoakPolicy(env, "bangbang").predict(None)[0])) == {-1.0, 1.0}
    walk = soak.SoakPolicy(env, "walk")
    steps = np.diff(np.array([walk.predict(None)[0] for _ in range(200)]), axis=0)
    assert 0.07 < steps.std() < 0.11  # sigma 0.1 per step (a little less where clipped)
    with pytest.raises(ValueError, match="action type"):
        soak.SoakPolicy(env, "sine")


def test_phi_tracker_matches_the_progress_terms():
    """The phi curve's per-step potential differences are the env's progress reward terms."""
    import gymnasium as gym

    from knotenv.eval.episode import run_episode
    from knotenv.policies.loading import load_policy
    from knotenv.training.phi_curve import PhiTracker

    env = gym.make(ENV, fidelity="fast")
    hook = PhiTracker()
    run_episode(env, load_policy("scripted-symmetric", env), seed=0, hooks=[hook], max_steps=120)
    assert len(hook.phis) == 120 and max(hook.phis) > 0.5  # the scripted plan winds the yarn
    assert np.isclose(hook.progress, hook.phis[-1] - hook.phi0, atol=1e-9)


def test_phi_curve_plays_only_the_checkpoints_in_the_asked_range(tmp_path):
    from knotenv.training import phi_curve
    from knotenv.training import run_dir as rd

    ck = tmp_path / rd.CHECKPOINTS
    ck.mkdir()
    for steps in (16384, 32768, 212992):
        (ck / f"{rd.PREFIX}_{steps}_steps.zip").write_bytes(b"")
    assert [s for s, _ in phi_curve.checkpoints(tmp_path)] == [16384, 32768, 212992]
    assert [s for s, _ in phi_curve.checkpoints(tmp_path, 20000)] == [32768, 212992]
    assert [s for s, _ in phi_curve.checkpoints(tmp_path, 0, 32768)] == [16384, 32768]
    with pytest.raises(SystemExit):  # an empty range is refused before anything is played
        phi_curve.main([str(tmp_path), "--from-steps", "300000"])


class Explode:
    """Fault injection: after the first step, give the yarn an absurd velocity; the next step goes unstable."""

    def on_step(self, env, obs, action, reward, info, policy):
        u = knot_task(env)
        if u.sim.time < 1.5 * u.dt:
            u.sim.data.qvel[:] = 1e9


def test_unstable_episodes_are_counted_with_their_seeds():
    c = soak.soak_cell(ENV, "fast", 0, "delta", "walk", 2, None, seed=7, extra_hooks=[Explode()], max_steps=4)
    assert c["unstable"] == 2 and c["unstable_seeds"] == [7, 8] and c["unstable_at_step"] == [2, 2]
    assert cell([])["unstable_seeds"] == []
