"""Every WeaverConfig field acts on the simulation: nudging it changes the compiled model, the reset state,
or (for the grasp-capture fields, which act only when a jaw closes) the grasp decision."""

import dataclasses

import mujoco
import numpy as np
import pytest

from knotenv.config import WeaverConfig, make_config
from knotenv.sim.simulator import Simulator

RUNTIME_ONLY = {"grip_capture", "pile_jaw_half_height", "handler_hold"}  # tested below through Simulator._in_jaw;
# handler_hold acts only under load: tests/test_sim.py::test_the_pile_handler_lets_go_when_pulled_harder_than_its_hold
MODEL_ARRAYS = [
    "body_pos", "body_mass", "body_inertia", "body_gravcomp", "geom_size", "geom_pos", "geom_friction",
    "jnt_range", "dof_damping", "dof_armature", "actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange",
    "actuator_forcerange", "eq_solref", "eq_data", "qpos0",
]  # fmt: skip


def _fingerprint(cfg):
    sim = Simulator(cfg)
    m = sim.model
    return [getattr(m, a).copy() for a in MODEL_ARRAYS] + [sim.data.qpos.copy()]


def _nudged(value, f):
    lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
    if isinstance(value, bool):
        return not value
    if isinstance(value, tuple):
        return (value[0] * 0.9, value[1]) if value[0] != 0 else (value[0], value[1] * 0.9)
    new = value * 1.1 if value != 0 else 1e-4
    if hi is not None and new > hi:
        new = value * 0.9
    if lo is not None and new < lo:
        new = lo
    return type(value)(new)


BASE = make_config(fidelity="fast")
FIELDS = [f for f in dataclasses.fields(WeaverConfig) if f.name not in RUNTIME_ONLY]


@pytest.fixture(scope="module")
def base_print():
    return _fingerprint(BASE)


@pytest.mark.parametrize("f", FIELDS, ids=[f.name for f in FIELDS])
def test_every_weaver_field_changes_the_model_or_the_reset_state(f, base_print):
    cfg = make_config({f"weaver.{f.name}": _nudged(getattr(BASE.weaver, f.name), f)}, fidelity="fast")
    got = _fingerprint(cfg)
    assert any(a.shape != b.shape or not np.array_equal(a, b) for a, b in zip(got, base_print, strict=True)), f.name


def test_the_grasp_capture_fields_decide_whether_a_closing_jaw_catches():
    sim = Simulator(BASE)
    w = BASE.weaver
    finger = sim.grasps["grasp_l"][0]
    pile = sim.grasps["pile_0"][0]
    assert sim._in_jaw(finger, np.array([0.0, 0.0, 0.9 * w.grip_capture]), w.grip_capture)
    assert not sim._in_jaw(finger, np.array([0.0, 0.0, 1.1 * w.grip_capture]), w.grip_capture)
    inside = np.array([0.0, 0.0, 0.9 * w.pile_jaw_half_height])
    assert sim._in_jaw(pile, inside, w.grip_capture)
    assert not sim._in_jaw(pile, inside * 1.2, w.grip_capture)
    assert mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "weaver/pile_jaw") >= 0


def _spread_both_jaws(coupling_solref: float) -> tuple[float, float, float, float]:
    """Open the spreader by 1 mm at the warp sheet (standard fidelity, no yarn in the way) and return
    (left jaw, right jaw) travel and (left, right) target-warp shift at the jaws' height, m."""
    cfg = make_config({"weaver.coupling_solref": coupling_solref}, fidelity="standard")
    sim = Simulator(cfg)
    m, d = sim.model, sim.data
    names = [a.name for a in sim.actuators]
    ctrl = sim.ctrl_default.copy()
    ctrl[names.index("spreader_reach")] = 0.0  # first into the central gap, closed
    sim.set_ctrl(ctrl)
    for _ in range(40):
        assert sim.step()
    z = sim.data.geom_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "weaver/spreader_jaw_l")][2]
    x0 = [np.interp(z, w[:, 2], w[:, 0]) for w in sim.warp_points()]
    ctrl[names.index("spreader_open")] = 1.0e-3  # then open
    sim.set_ctrl(ctrl)
    for _ in range(30):
        assert sim.step()
    q = [d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"weaver/spreader_j{s}")]] for s in "lr"]
    x1 = [np.interp(z, w[:, 2], w[:, 0]) for w in sim.warp_points()]
    k = len(x0) // 2  # the target pair is the middle two warps
    return q[0], q[1], x0[k - 1] - x1[k - 1], x1[k] - x0[k]


def test_the_spreader_crank_drives_both_jaws_and_spreads_both_target_warps():
    """One crank drives both jaws (thesis's double slider crank): the undriven right jaw follows the left, and
    both target warps move out by about the same amount. At MuJoCo's default 20 ms coupling the right jaw,
    which weighs a gram, is pushed back by its 15 N warp and only the left warp is spread: the test fails."""
    jl, jr, dl, dr = _spread_both_jaws(make_config(fidelity="standard").weaver.coupling_solref)
    assert abs(jl - jr) < 0.05e-3, (jl, jr)
    assert dl > 0.3e-3 and dr > 0.3e-3 and abs(dl - dr) < 0.1e-3, (dl, dr)
    jl, jr, dl, dr = _spread_both_jaws(0.02)
    assert abs(jl - jr) > 0.2e-3 or abs(dl - dr) > 0.2e-3, (jl, jr, dl, dr)
