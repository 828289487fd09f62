"""The speed-lever fields (#12) reach the compiled model, and the model they build is still the scene."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from knotenv.config import ConfigError, make_config
from knotenv.sim.simulator import Simulator
from knotenv.sim.yarn import segment_lengths


def _sim(fidelity="standard", **kv):
    return Simulator(make_config({k.replace("__", "."): v for k, v in kv.items()}, fidelity))


@pytest.mark.parametrize("fidelity", ["standard", "fast"])
def test_island_off_sets_the_disable_flag(fidelity):
    on, off = _sim(fidelity, sim__island=True), _sim(fidelity, sim__island=False)
    bit = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    assert not on.model.opt.disableflags & bit
    assert off.model.opt.disableflags & bit
    assert off.model.nv == on.model.nv


@pytest.mark.parametrize("layout", ["dense", "sparse"])
def test_jacobian_layout_reaches_the_model_and_keeps_the_step(layout):
    """``sim.jacobian`` sets MuJoCo's layout; the same equations in either layout give the same step to rounding."""
    auto, other = _sim("fast", sim__jacobian="auto"), _sim("fast", sim__jacobian=layout)
    assert other.model.opt.jacobian == getattr(mujoco.mjtJacobian, f"mjJAC_{layout.upper()}")
    assert auto.model.opt.jacobian == mujoco.mjtJacobian.mjJAC_AUTO
    for s in (auto, other):
        s.reset()
        s.step(20)
    np.testing.assert_allclose(other.data.qpos, auto.data.qpos, atol=1e-9)


def test_tolerance_reaches_the_solver():
    assert _sim(sim__tolerance=1e-5).model.opt.tolerance == pytest.approx(1e-5)


@pytest.mark.parametrize("fidelity", ["standard", "fast"])
def test_hinge_pair_yarn_drops_the_twist_dof_and_keeps_the_pose(fidelity):
    ball, hinge = _sim(fidelity, yarn__joint_type="ball"), _sim(fidelity, yarn__joint_type="hinge_pair")
    n = ball.cfg.yarn.segments
    assert ball.model.nv - hinge.model.nv == n - 1  # one twist DoF per inter-segment joint
    m = hinge.model
    yarn_joints = [j for j in range(m.njnt) if m.joint(j).name.startswith("yarn/yj")]
    assert len(yarn_joints) == 2 * (n - 1)
    assert all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in yarn_joints)
    lengths = segment_lengths(ball.cfg.yarn)
    k = ball.cfg.yarn.bending_stiffness / ((lengths[:-1] + lengths[1:]) / 2)  # k[t]: between segments t and t+1
    by_joint = {m.joint(j).name: m.jnt_stiffness[j] for j in yarn_joints}
    for j in [*range(n // 2), *range(n // 2 + 1, n)]:  # segment j's joint, toward the middle segment n // 2
        t = j - 1 if j > n // 2 else j
        assert by_joint[f"yarn/yj{j}_y"] == by_joint[f"yarn/yj{j}_z"] == pytest.approx(k[t], rel=1e-12)
    # The presented inverted U is reproduced as well as with ball joints.
    np.testing.assert_allclose(hinge.yarn_points(), ball.yarn_points(), atol=1e-9)


def test_hinge_pair_yarn_bends_out_of_plane():
    """A yarn on hinge pairs still bends about both axes: a sideways poke turns the tip out of the plane."""
    s = _sim(yarn__joint_type="hinge_pair")
    m, d = s.model, s.data
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "yarn/yj3_z")
    before = s.yarn_points()[0].copy()
    d.qpos[m.jnt_qposadr[j]] += 0.3
    mujoco.mj_kinematics(m, d)
    assert np.linalg.norm(s.yarn_points()[0] - before) > 1e-4


@pytest.mark.parametrize("fidelity", ["standard", "fast"])
def test_static_neighbour_warps_have_no_dof_and_keep_their_place(fidelity):
    chain, static = _sim(fidelity), _sim(fidelity, warp__neighbour_model="static")
    w = chain.cfg.warp
    n_nb = 2 * w.n_neighbours
    # Each chained neighbour has a tensioner slide and two hinges per link.
    assert chain.model.nv - static.model.nv == n_nb * (1 + 2 * w.neighbour_segments)
    tl, tr = static.target_warps
    for k in range(static.n_warps):
        body = static.model.body(f"loom/w{k}_s0")
        if k in (tl, tr):
            assert body.jntnum[0] == 2
        else:
            assert body.jntnum[0] == 0 and body.weldid[0] == 0  # welded to the world
    pc, ps = chain.warp_points(), static.warp_points()
    assert ps.shape == pc.shape
    np.testing.assert_allclose(ps[:, :, :2], pc[:, :, :2], atol=2e-4)  # same x, y
    t = static.warp_tensions()
    nb = [k for k in range(static.n_warps) if k not in (tl, tr)]
    np.testing.assert_allclose(t[nb], w.tension)
    assert (t[[tl, tr]] > 0).all()


def test_static_neighbours_block_the_yarn():
    """A static neighbour is still a collider for the yarn (same contact classes as a chained one)."""
    s = _sim(warp__neighbour_model="static")
    m = s.model
    g = m.geom("loom/w0_g0").id
    y = m.geom("yarn/yg0").id
    assert (m.geom_contype[g] & m.geom_conaffinity[y]) or (m.geom_contype[y] & m.geom_conaffinity[g])


@pytest.mark.parametrize(
    "key,value", [("yarn.joint_type", "hinge"), ("warp.neighbour_model", "rigid"), ("sim.island", "maybe")]
)
def test_bad_lever_values_name_the_field(key, value):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        make_config({key: value})


def test_interleaved_ratio_plays_both_sides_on_the_same_seeds():
    """Lockstep A/B: same seed, same episode at equal settings; a different setting is timed on its own side."""
    from knotenv.bench.interleave import interleaved

    short = {"task.time_limit": 0.5}
    r = interleaved({**short, "sim.island": True}, {**short, "sim.island": False}, "fast", [10000], level=1)
    assert r["old_sim_s"] == pytest.approx(0.5, abs=0.02) and r["new_sim_s"] == pytest.approx(0.5, abs=0.02)
    assert r["old_failures"] == r["new_failures"] == ["time limit"]
    assert r["speedup"] == pytest.approx(r["old_cpu_per_sim_s"] / r["new_cpu_per_sim_s"])
    assert r["old_cpu_per_sim_s"] > 0 and r["new_cpu_per_sim_s"] > 0


def test_self_exclude_sets_which_yarn_segments_never_collide():
    """``yarn.self_exclude`` (fast: 3, a speed crutch): segment pairs up to that far apart are excluded from contact."""
    pairs = {}
    for k in (2, 3):
        m = Simulator(make_config({"yarn.self_exclude": k}, fidelity="fast")).model
        body = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): b for b in range(m.nbody)}
        sig = set(m.exclude_signature.tolist())
        pairs[k] = {
            (i, j)
            for i in range(20)
            for j in range(i + 1, 20)
            if (body[f"yarn/seg{i}"] << 16) + body[f"yarn/seg{j}"] in sig
            or (body[f"yarn/seg{j}"] << 16) + body[f"yarn/seg{i}"] in sig
        }
    assert (0, 2) in pairs[2] and (0, 3) not in pairs[2]
    assert (0, 3) in pairs[3] and (0, 4) not in pairs[3] and pairs[2] < pairs[3]
