"""The loom cycle: mechanism phases (on simulated positions), the wrapping env, refusals.

Kept fast: the mechanism tests need no knot env; the env tests use ``fidelity="fast"``
and 1×1 / 1×2 patches.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.config import ConfigError
from knotenv.envs.knot import knot_task
from knotenv.loom.config import LoomConfig, make_loom_config
from knotenv.loom.mechanisms import LoomMechanisms, MechanismFault, Trapezoid, geneva_angle
from knotenv.loom.patterns import Pattern, PatternError, save_text
from knotenv.loom.yarn_colour import hex_to_rgba
from knotenv.policies.scripted import SymmetricKnotPolicy

PITCH, TENSION = 2.5e-3, 15.0


def _mech(lc: LoomConfig | None = None, knots: int = 3) -> LoomMechanisms:
    return LoomMechanisms(lc or LoomConfig(), knots=knots, pitch=PITCH, tension=TENSION, palette_size=6)


# ------------------------------------------------------------------------------------------ mechanisms
def test_shed_opens_to_its_target_and_reverses():
    m = _mech()
    lc = m.lc
    y = m.geo.shed_open
    assert math.isclose(y, lc.loom.heddle_z * math.tan(math.radians(90 - lc.loom.working_angle)))
    m.shed(+1, "open", trace=True)
    tr = m.last_trace
    tol = lc.heddle.drive.tolerance
    assert abs(tr["heddle/front"][-1] + y) <= tol and abs(tr["heddle/back"][-1] - y) <= tol
    # rack and pinion: the two platforms always move in opposite directions
    assert np.allclose(tr["heddle/front"], -tr["heddle/back"], atol=1e-5)
    m.shed(-1, "counter", trace=True)
    assert abs(m.q("heddle/front") - y) <= tol and abs(m.q("heddle/back") + y) <= tol


def test_heddle_load_is_the_warp_tension_through_the_shed_angle():
    m = _mech()
    m.shed(+1, "open")
    y = abs(m.q("heddle/front"))
    lf = m.lc.loom
    expected = TENSION * (math.sin(math.atan(y / lf.heddle_z)) + math.sin(math.atan(y / (lf.beam_z - lf.heddle_z))))
    assert m.loads["heddle_force_per_warp"] == pytest.approx(expected, rel=0.02)
    # at the thesis's working angle that is App. A's 2·15 N·cos 86° ≈ 2.1 N per warp
    assert m.loads["heddle_force_per_warp"] == pytest.approx(2 * TENSION * math.cos(math.radians(86)), rel=0.05)


def test_weft_carrier_crosses_the_full_width_both_ways():
    m = _mech()
    outer = m.geo.warp_x[-1]
    m.weft_pass("pass 1", trace=True)
    x = m.last_trace["weft/carrier"]
    assert x[0] < -outer and x[-1] > outer
    m.weft_pass("pass 2", trace=True)
    x = m.last_trace["weft/carrier"]
    assert x[0] > outer and x[-1] < -outer


def test_beat_up_brings_the_weft_to_the_fell():
    m = _mech()
    m.weft_pass("pass 1")
    assert m.q("sley/weft") == pytest.approx(m.lc.weft.insertion_z)  # the new pick lies in the shed
    m.beat_up(trace=True)
    w = m.last_trace["sley/weft"]
    assert w[0] > m.lc.weft.insertion_z - 1e-3
    assert w[-1] - m.lc.sley.weft_radius <= m.lc.sley.drive.tolerance
    assert m.q("sley/swing") == pytest.approx(m.lc.sley.swing_angle, abs=0.01)  # comb back out of the sheet


def test_pile_preparation_selects_indexes_and_cuts():
    m = _mech()
    n = m.lc.pile.handlings
    w0 = m.q("pile/wheel")
    times, color = m.prepare_pile(3)
    assert color == 3
    # the colour is the pile of the handling that drew at the tube and stopped at the weaver (simulated wheel);
    # a wrong-colour path is in tests/test_loom_faults.py
    assert m.last_pile["presented_handling"] == m.last_pile["cut_handling"] is not None
    assert all(h == -1 for h in m.handler)  # the weaver took it
    steps = m.lc.pile.indexes_per_knot
    assert m.q("pile/wheel") - w0 == pytest.approx(steps * 2 * math.pi / n, abs=m.lc.pile.angle_tolerance)
    assert m.q("pile/knife") <= m.lc.pile.knife_tolerance  # knife back open
    assert all(t > 0 for t in times.values())
    knife = [p for p in m.log if p.mechanism == "knife"]
    assert [p.phase for p in knife] == ["cut", "open"]


def test_arm_travels_to_each_pair():
    m = _mech(knots=4)
    for k in (3, 1):
        m.arm_to_pair(k)
        assert m.q("arm/x") == pytest.approx(m.geo.pair_x(k), abs=m.lc.arm.drive.tolerance)
    assert m.geo.pair_x(1) - m.geo.pair_x(0) == pytest.approx(2 * PITCH)


def test_the_fell_rises_one_row_height_per_woven_row_and_the_mechanisms_follow():
    m = _mech(knots=2)
    h = m.lc.loom.row_height
    assert h > 0
    for row in range(3):
        m.row_weaving()
        fell = row * h  # the wefts of this row are beaten onto the knots of the rows below
        assert m.fell_z == pytest.approx(fell)
        assert m.q("sley/weft") - fell - m.lc.sley.weft_radius <= m.lc.sley.drive.tolerance  # the weft lies on the fell
        m.arm_to_pair(row % 2)
        assert m.q("arm/z") == pytest.approx(fell, abs=m.lc.arm.drive.tolerance)  # the weaver works at the fell
        z = m.data.site_xpos[m.model.site("warp/w0_fell").id, 2]
        assert z == pytest.approx(fell)  # the warps leave the carpet at the fell
    m.reset()
    assert m.fell_z == 0.0 and m.rows_woven == 0
    flat = _mech(make_loom_config({"loom.row_height": 0.0}), knots=2)
    for _ in range(2):
        flat.row_weaving()
    assert flat.fell_z == 0.0


def test_per_warp_tensions_set_the_warp_loads():
    m = _mech(knots=2)
    n = m.geo.n_warps
    x = m.geo.warp_x + np.linspace(-1e-4, 1e-4, n)
    m.set_warps(x, np.full(n, 2 * TENSION))
    m.reset()
    m.shed(+1, "open")
    assert m.loads["heddle_force_per_warp"] == pytest.approx(2 * 2 * TENSION * math.cos(math.radians(86)), rel=0.05)
    assert m.geo.pair_x(0) == pytest.approx((x[2] + x[3]) / 2)
    with pytest.raises(ValueError, match="warp positions"):
        m.set_warps(x[:-1], np.full(n, TENSION))


def test_phase_time_comes_from_the_simulated_motion():
    m = _mech()
    t = m.weft_pass("p")
    wc = m.lc.weft.drive
    planned = Trapezoid(-m.geo.carrier_park, m.geo.carrier_park, wc.speed, wc.accel).duration
    assert t == pytest.approx(planned, rel=0.05)  # a strong drive follows its speed profile (plus settling)
    # same plan, a drive too weak for the carrier's inertia: the simulated crossing takes longer
    weak = make_loom_config({"weft.drive.force": 0.5})
    assert _mech(weak).weft_pass("p") > 1.2 * t
    assert _mech(knots=8).weft_pass("p") > t  # a wider patch is a longer crossing


def test_too_weak_a_sley_is_a_fault():
    lc = make_loom_config({"sim.phase_timeout": 0.3})
    # the knot env's beat-up force per metre of weft (weft.beat_force_per_width), so weak the press stalls
    m = LoomMechanisms(lc, knots=3, pitch=PITCH, tension=TENSION, palette_size=6, beat_force_per_width=10.0)
    m.weft_pass("p")
    with pytest.raises(MechanismFault, match="sley"):
        m.beat_up()


def test_geneva_law_indexes_by_one_slot_per_turn():
    n = 4
    assert geneva_angle(0.0, n)[0] == 0.0
    assert geneva_angle(2 * math.pi, n)[0] == pytest.approx(2 * math.pi / n)
    phis = np.linspace(0, 4 * math.pi, 2001)
    b = np.array([geneva_angle(p, n)[0] for p in phis])
    assert np.all(np.diff(b) >= -1e-12) and np.max(np.abs(np.diff(b))) < 0.05  # monotonic and continuous
    dwell = phis % (2 * math.pi) < math.pi / 2 + math.pi / n - 0.01
    assert np.allclose(np.diff(b)[dwell[:-1]], 0.0)


def test_trapezoid_profile_reaches_its_goal():
    p = Trapezoid(0.0, 0.1, 0.5, 5.0)
    assert p(p.duration)[0] == 0.1 and p(p.duration / 2)[1] <= 0.5 + 1e-12
    q, v, a = p(0.5 * p.ta)
    assert a == 5.0 and v == pytest.approx(2.5 * p.ta)


def test_loom_config_refusals():
    with pytest.raises(ConfigError, match=r"heddle\.drive\.speed=-1\.0 is out of range; allowed \[0\.001, 5\.0\]"):
        make_loom_config({"heddle.drive.speed": -1.0})
    with pytest.raises(ConfigError, match="unknown config key"):
        make_loom_config({"heddle.nope": 1})
    with pytest.raises(ConfigError, match="loom.heddle_z"):
        make_loom_config({"loom.heddle_z": 0.5, "loom.beam_z": 0.3})


# ------------------------------------------------------------------------------------------ env
def _two_colour_pattern() -> Pattern:
    return Pattern(np.array([[0, 1]]), ["#b22222", "#2f4f8f"], "two")


@pytest.fixture(scope="module")
def woven():
    """One 1×2 patch tied by the scripted knot, every step recorded (standard fidelity: the fast knot is loose)."""
    env = gym.make("knotenv/LoomCycle-v0", pattern=_two_colour_pattern())
    policy = SymmetricKnotPolicy(env)
    obs, info = env.reset(seed=3)
    steps = [(obs, None, info)]
    while True:
        action, _ = policy.predict(obs)
        obs, reward, term, trunc, info = env.step(action)
        steps.append((obs, reward, info))
        if term or trunc:
            break
    yield env, steps, term, trunc
    env.close()


def test_patch_has_the_right_colours_and_verified_knots(woven):
    env, steps, term, trunc = woven
    assert term and not trunc
    info = steps[-1][2]
    carpet = info["carpet"]
    assert len(carpet) == 1 and len(carpet[0]) == 2
    for k, cell in enumerate(carpet[0]):
        assert cell["target_color"] == k and cell["color"] == k
        assert cell["class"] == "symmetric" and cell["verified"] and cell["holds"]
    s = info["summary"]
    assert s["pattern_fidelity"] == 1.0 and info["is_success"]
    assert s["knots_per_minute"] > 0 and s["loom_time"] > sum(c["time"] for c in carpet[0])
    assert set(s["time_shares"]) >= {"heddle", "weft", "sley", "arm", "colour", "geneva", "knife", "cutter", "knot"}
    assert sum(s["time_shares"].values()) == pytest.approx(1.0)


def test_reward_terms_sum_to_the_reward(woven):
    _, steps, _, _ = woven
    knots_done = 0
    for _, reward, info in steps[1:]:
        assert sum(info["reward_terms"].values()) == pytest.approx(reward, abs=1e-9)
        knots_done += info["knot_done"]
        if info["knot_done"]:
            assert info["reward_terms"]["pattern"] > 0 and info["knot_final_info"]["is_success"]
    assert knots_done == 2


def test_the_second_knot_is_tied_beside_the_first(woven):
    """Knots stay on the warps: the second knot's scene holds the first knot's final shape, two pitches left."""
    env, steps, _, _ = woven
    first = next(s[2]["knot_final_info"] for s in steps[1:] if s[2]["knot_done"])
    task = env.unwrapped.knot_task
    sim, cfg = task.sim, task.cfg
    p = np.asarray(first["knot_shape"]) + [-2 * cfg.warp.pitch, 0.0, cfg.fell.z_top]
    mocap = sim.model.body_mocapid[sim.model.geom_bodyid[sim.neighbour_geoms]]
    np.testing.assert_allclose(sim.data.mocap_pos[mocap], (p[1:] + p[:-1]) / 2)
    # drawn in the first knot's colour (the pattern's colour 0), while the second yarn has colour 1
    np.testing.assert_allclose(sim.model.geom_rgba[sim.neighbour_geoms[0]], hex_to_rgba("#b22222"))


def test_without_neighbour_knots_every_knot_is_tied_alone():
    env = gym.make(
        "knotenv/LoomCycle-v0",
        pattern=_two_colour_pattern(),
        fidelity="fast",
        loom_config={"sim": {"neighbour_knots": False}},
    )
    assert len(env.unwrapped.knot_task.sim.neighbour_geoms) == 0
    on = gym.make("knotenv/LoomCycle-v0", pattern=_two_colour_pattern(), fidelity="fast")
    assert len(on.unwrapped.knot_task.sim.neighbour_geoms) == on.unwrapped.knot_task.cfg.yarn.segments


def test_observation_carries_the_loom_context(woven):
    env, steps, _, _ = woven
    loom = env.unwrapped
    n_knot = max(s.stop for s in loom.knot_task.obs_layout.values())
    obs0, _, info0 = steps[0]
    assert obs0.shape == env.observation_space.shape == (n_knot + 3 + 2,)
    ctx = loom.decode_context(obs0)
    assert (ctx["row"], ctx["column"], ctx["target_color"]) == (0, 0, 0) and not ctx["carpet"].any()
    # after the first knot: the next knot's first observation, with the first cell done
    i = next(i for i, s in enumerate(steps) if s[2].get("knot_done"))
    ctx = loom.decode_context(steps[i][0])
    assert (ctx["column"], ctx["target_color"]) == (1, 1) and list(ctx["carpet"][0]) == [1.0, 0.0]
    assert loom.knot_task.decode_obs(steps[i][0])["time"][0] == 0.0  # the knot env was reset
    assert info0["loom"]["loom_time"] > 0  # the row's mechanisms ran before the first knot


def test_failed_knot_is_marked_and_penalised():
    env = gym.make(
        "knotenv/LoomCycle-v0",
        pattern=Pattern(np.array([[0]]), ["#b22222"]),
        fidelity="fast",
        config={"task.time_limit": 0.5},
    )
    obs, _ = env.reset(seed=0)
    task = knot_task(env)
    hold = task.ctrl_to_action(np.array([a.home for a in task.actuators]))
    while True:
        obs, reward, term, trunc, info = env.step(hold)
        if term or trunc:
            break
    cell = info["carpet"][0][0]
    assert not cell["verified"] and cell["failure_reason"] == "time limit"
    assert info["reward_terms"]["miss"] < 0 and info["reward_terms"]["pattern"] == 0
    assert env.unwrapped.decode_context(obs)["carpet"][0, 0] == -1.0
    assert not info["is_success"] and info["summary"]["pattern_fidelity"] == 0.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(hold)
    env.close()


def test_knot_obs_mode_and_delegation():
    env = gym.make("knotenv/LoomCycle-v0", pattern="eye", rows=1, knots=1, fidelity="fast", obs_mode="knot")
    obs, info = env.reset(seed=0)
    loom = env.unwrapped
    assert obs.shape == loom.knot_env.observation_space.shape
    assert info["loom"]["context"].shape == (3 + 1,)
    assert knot_task(env) is loom.knot_env.unwrapped  # policies and viewers reach the knot env this way
    assert not hasattr(loom, "sim")  # the loom does not pose as a knot env
    assert loom.action_space == loom.knot_env.action_space
    env.close()


def test_bad_patterns_are_refused(tmp_path):
    with pytest.raises(PatternError, match="at most 22 knots"):
        gym.make("knotenv/LoomCycle-v0", pattern="star", rows=1, knots=30, fidelity="fast")
    bad = tmp_path / "bad.txt"
    bad.write_text("# palette: R=#b22222\nRQ\n")
    with pytest.raises(PatternError, match="unknown colour character 'Q'"):
        gym.make("knotenv/LoomCycle-v0", pattern=str(bad), fidelity="fast")
    empty = tmp_path / "empty.txt"
    empty.write_text("# palette: R=#b22222\n")
    with pytest.raises(PatternError, match="empty"):
        gym.make("knotenv/LoomCycle-v0", pattern=str(empty), fidelity="fast")
    many = Pattern(np.arange(7).reshape(1, 7), [f"#0000{i:02x}" for i in range(7)], "seven")
    with pytest.raises(PatternError, match="palette_size"):
        gym.make("knotenv/LoomCycle-v0", pattern=save_text(many, tmp_path / "seven.txt"), fidelity="fast")
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("knotenv/LoomCycle-v0", pattern="star", obs_mode="rgb")


def test_weave_cli_writes_json_and_image(tmp_path, capsys):
    import json
    from pathlib import Path

    from knotenv.cli import weave

    pat = save_text(Pattern(np.array([[1]]), ["#b22222", "#2f4f8f"], "one"), tmp_path / "one.txt")
    rc = weave.main(
        [
            "--pattern",
            str(pat),
            "--fidelity",
            "fast",
            "--quiet",
            "--json",
            str(tmp_path / "r.json"),
            "--image",
            str(tmp_path / "r.png"),
            "--loom-config",
            str(Path(__file__).parents[1] / "configs" / "loom.yaml"),
        ]
    )
    assert rc == 0
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["carpet"][0][0]["color"] == 1 and r["target"]["grid"] == [[1]]
    assert r["knots_total"] == 1 and r["pattern_fidelity"] == r["knots_ok"] / r["knots_total"]
    assert r["knots_per_minute"] > 0
    assert set(r["time_shares"]) >= {"heddle", "weft", "sley", "knot"} and "weave" in r["command"]
    assert (tmp_path / "r.png").stat().st_size > 0
    assert "pattern fidelity" in capsys.readouterr().out
    assert weave.main(["--pattern", "star", "--knots", "40", "--fidelity", "fast"]) == 2  # refused, clear message
    assert "at most 22 knots" in capsys.readouterr().err
