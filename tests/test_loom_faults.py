"""The loom's colour is physical and its faults have their effects (issue 13).

Mechanism tests drive :class:`LoomMechanisms` alone; env tests use ``fidelity="fast"`` and 1×2 patches.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import knotenv  # noqa: F401
from knotenv.envs.knot import knot_task
from knotenv.eval.episode import run_episode
from knotenv.loom.config import make_loom_config
from knotenv.loom.mechanisms import KnifeFault, LoomMechanisms, WeftBreak
from knotenv.loom.patterns import Pattern
from knotenv.loom.render import WRONG_RGB, render_carpet
from knotenv.loom.yarn_colour import hex_to_rgba, yarn_rgba
from knotenv.policies.scripted import SymmetricKnotPolicy

PAL = ["#b22222", "#2f4f8f"]


def _mech(over: dict | None = None, seed: int = 0) -> LoomMechanisms:
    m = LoomMechanisms(make_loom_config(over), knots=3, pitch=2.5e-3, tension=15.0, palette_size=6)
    m.reset(np.random.default_rng(seed))
    return m


# ------------------------------------------------------------------------------------------ mechanisms
def test_the_colour_is_the_pile_in_the_handling_the_wheel_stopped_at():
    m = _mech()
    slot = 2 * math.pi / m.lc.pile.handlings
    for c in (3, 1, 4):
        _, col = m.prepare_pile(c)
        assert col == c
        k, at = m.wheel_slot()  # read from the simulated wheel joint
        assert at and m.last_pile["presented_handling"] == (m.lc.pile.indexes_per_knot - k) % m.lc.pile.handlings
    assert m.q("pile/wheel") == pytest.approx(3 * m.lc.pile.indexes_per_knot * slot, abs=m.lc.pile.angle_tolerance)
    # Nudge the wheel one slot on after the cut (the controller does not know): the same commands now
    # present an empty handling, so the colour cannot come from the commanded tube.
    cut = m.cut

    def cut_then_nudge(drawn_by):
        t = cut(drawn_by)
        m.wheel_offset += slot
        return t

    m.cut = cut_then_nudge
    _, col = m.prepare_pile(2)
    assert col == -1 and 2 in m.handler


def test_a_geneva_slip_is_undetected_and_the_weaver_gets_no_pile():
    m = _mech({"faults.geneva_slip": 1.0})
    slot = 2 * math.pi / m.lc.pile.handlings
    _, col = m.prepare_pile(3)
    assert col == -1 and m.fault_counts["geneva_slip"] == 2
    # no fault raised: the wheel really went two slots per driver turn
    assert m.q("pile/wheel") == pytest.approx(4 * slot, abs=m.lc.pile.angle_tolerance)
    assert 3 in m.handler  # the cut pile is still on the handler, in the wrong handling


def test_slips_later_present_a_stale_pile_of_another_colour():
    m = _mech({"faults.geneva_slip": 0.3}, seed=1)
    out = [(c, m.prepare_pile(c)[1], m.last_pile["geneva_slips"]) for c in [0, 1, 2, 3, 4, 5] * 2]
    wrong = [(c, got) for c, got, _ in out if got != c]
    assert any(got >= 0 for _, got in wrong), out  # a wrong colour, not only empty handlings
    assert all(slips > 0 for c, got, slips in out if got != c)  # only slipped knots go wrong
    assert all(got == c for c, got, slips in out if slips == 0)


def test_same_seed_same_faults_and_zero_rate_none():
    a = [_mech({"faults.geneva_slip": 0.3}, seed=5).prepare_pile(c)[1] for c in (0, 1, 2)]
    b = [_mech({"faults.geneva_slip": 0.3}, seed=5).prepare_pile(c)[1] for c in (0, 1, 2)]
    assert a == b
    m = _mech(seed=5)
    assert [m.prepare_pile(c)[1] for c in (0, 1, 2, 3)] == [0, 1, 2, 3] and not any(m.fault_counts.values())


def test_a_knife_failure_is_detected_and_retried():
    base = _mech()
    t0, _ = base.prepare_pile(2)
    m = _mech({"faults.knife_fail": 0.5}, seed=2)
    t1, col = m.prepare_pile(3)
    assert m.last_pile["knife_retries"] == 1 and col == 3  # the retry cut the right pile
    assert t1["knife"] > t0["knife"] + m.lc.faults.knife_detect_time * 0.9
    assert any(p.phase == "cut (failed)" for p in m.log) and any(p.phase == "cut (retry 1)" for p in m.log)
    with pytest.raises(KnifeFault, match="knife_retries=3"):
        _mech({"faults.knife_fail": 1.0}).prepare_pile(2)


def test_a_broken_weft_halts_the_loom():
    m = _mech({"faults.weft_break": 1.0})
    with pytest.raises(WeftBreak, match="weft stop motion"):
        m.row_weaving()
    assert m.fault_counts["weft_break"] == 1
    assert abs(m.q("weft/carrier")) < m.geo.carrier_park  # it stopped in the shed


def test_fault_rates_are_checked():
    with pytest.raises(Exception, match=r"faults\.geneva_slip"):
        make_loom_config({"faults.geneva_slip": 1.5})


# ------------------------------------------------------------------------------------------ env
def _weave(loom_config=None, seed=0, randomize=0, hooks=()):
    env = gym.make(
        "knotenv/LoomCycle-v0",
        pattern=Pattern(np.array([[0, 1]]), PAL, "two"),
        fidelity="fast",
        randomize=randomize,
        loom_config=loom_config,
    )
    ep = run_episode(env, SymmetricKnotPolicy(env), seed=seed, hooks=hooks)
    return env, ep


class _Phases:
    """Collects every mechanism phase the env reports (each once)."""

    def __init__(self):
        self.phases = []

    def on_reset(self, env, obs, info, policy):
        self.phases += info["loom"]["mechanism_phases"]

    def on_step(self, env, obs, action, reward, info, policy):
        self.phases += info["loom"]["mechanism_phases"]


class _YarnSpy:
    """Records, per knot, the knot env's yarn colour and sampled config at the knot's first step."""

    def __init__(self):
        self.rows = []

    def _grab(self, env, info):
        task = knot_task(env)
        self.rows.append((tuple(yarn_rgba(task.sim.model)), info["yarn_color"], task.cfg.warp.pitch))

    def on_reset(self, env, obs, info, policy):
        self._grab(env, info)

    def on_step(self, env, obs, action, reward, info, policy):
        if info.get("knot_done") and not info.get("summary"):
            self._grab(env, info)


def test_the_knot_yarn_carries_the_pile_colour_and_the_cell_takes_it():
    spy, ph = _YarnSpy(), _Phases()
    env, ep = _weave(hooks=[spy, ph])
    names = [p[1] for p in ph.phases]
    assert names.count("select tube") == 2 and names.count("open shed") == 1  # each phase reported once
    busy = ep.info["summary"]["busy_times"]
    assert sum(p[2] for p in ph.phases if p[0] == "geneva") == pytest.approx(busy["geneva"])
    assert [r[1] for r in spy.rows] == PAL
    for rgba, hex_, _ in spy.rows:
        assert rgba == pytest.approx(hex_to_rgba(hex_))
    cells = ep.info["carpet"][0]
    assert [c["color"] for c in cells] == [0, 1]  # the colour knotted there, whether or not the knot verified
    verified = sum(c["verified"] for c in cells)
    assert ep.info["summary"]["pattern_fidelity"] == verified / len(cells)
    env.close()


def test_geneva_slips_make_wrong_cells_and_fidelity_drops():
    spy = _YarnSpy()
    env, ep = _weave({"faults.geneva_slip": 1.0}, hooks=[spy])
    s = ep.info["summary"]
    # no pile reached the weaver: every cell is a failure, whatever the knot did (the knot env's failures show as
    # "knot: ..." and take precedence in the count while issue #11 is open; the colour is -1 either way)
    assert s["pattern_fidelity"] == 0.0 and sum(s["failures"].values()) == 2
    assert all(c["color"] == -1 for c in ep.info["carpet"][0])
    assert all(r[1] is None and r[0][3] < 0.5 for r in spy.rows)  # no pile: the yarn is drawn faint grey
    assert s["fault_events"]["geneva_slip"] == 4 and s["fault"] is None  # undetected: no halt
    img = np.asarray(render_carpet(ep.info["carpet"], env.unwrapped.pattern))
    assert (img.reshape(-1, 3) == WRONG_RGB).all(axis=1).any()
    env.close()


def test_a_weft_break_truncates_before_any_knot():
    env, ep = _weave({"faults.weft_break": 1.0})
    s = ep.info["summary"]
    assert ep.steps == 1 and s["fault_cause"] == "weft_break" and s["knots_done"] == 0
    assert s["failures"] == {"not tied: loom halted (weft_break)": 2} and s["pattern_fidelity"] == 0.0
    env.close()


def test_pile_prep_overlaps_the_knot_and_shares_still_sum_to_one():
    _, serial = _weave({"sim.overlap_pile_prep": False})
    _, over = _weave()
    a, b = serial.info["summary"], over.info["summary"]
    pile = ("colour", "geneva", "knife")
    assert sum(b["busy_times"][m] for m in pile) == pytest.approx(sum(a["busy_times"][m] for m in pile), rel=0.05)
    assert b["pile_prep_hidden_time"] > 0 and a["pile_prep_hidden_time"] == 0
    assert b["loom_time"] == pytest.approx(a["loom_time"] - b["pile_prep_hidden_time"], rel=0.02)
    assert sum(b["time_shares"].values()) == pytest.approx(1.0)


@pytest.mark.slow
def test_each_knot_of_a_patch_draws_its_own_tolerances():
    spy = _YarnSpy()
    _weave(randomize=1, hooks=[spy])
    pitches = [r[2] for r in spy.rows]
    assert len(pitches) == 2 and pitches[0] != pitches[1]


def test_the_rerun_frame_carries_the_painted_yarn_colour():
    from knotenv.loom.yarn_colour import paint_yarn
    from knotenv.viz.frames import capture_frame

    env = gym.make("knotenv/SymmetricKnot-v0", fidelity="fast")
    env.reset(seed=0)
    paint_yarn(knot_task(env).sim.model, hex_to_rgba("#2f4f8f"))
    assert capture_frame(env)["yarn_rgb"] == (0x2F, 0x4F, 0x8F)
    env.close()


def test_faultrate_counts_each_outcome():
    from knotenv.bench.loom_faults import run

    clean = run("star", 2, 3, seeds=1, overrides={})
    assert clean["right"] == clean["knots"] == 6 and clean["colour_fidelity"] == 1.0
    slipped = run("star", 2, 3, seeds=2, overrides={"faults.geneva_slip": 1.0})
    assert slipped["right"] + slipped["no_pile"] + slipped["wrong_colour"] == slipped["knots"] == 12
    assert slipped["colour_fidelity"] < 1.0 and slipped["ci95"][1] < 1.0
