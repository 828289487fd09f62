"""Model builders: each part compiles and counts its parts; the warp tension is real physics."""

import mujoco
import numpy as np
import pytest

from knotenv.config import make_config
from knotenv.sim import warps, weaver, yarn
from knotenv.sim.common import FELL, FINGER, PUSHER, SPREADER, WARP, YARN, YARN_AFFINITY
from knotenv.sim.scene import build_scene
from knotenv.sim.simulator import Simulator


def collide(a_type, a_aff, b_type, b_aff):
    return bool((a_type & b_aff) or (b_type & a_aff))


def test_warps_compile_and_count():
    cfg = make_config().warp
    m = warps.build_warps(cfg).compile()
    n_w = 2 * cfg.n_neighbours + 2
    links = 2 * cfg.target_segments + (n_w - 2) * cfg.neighbour_segments
    assert m.nbody == 1 + n_w + links  # world + tensioners + links
    assert m.njnt == n_w + 2 * links  # one slide per warp, two hinges per link
    assert m.nu == n_w and m.neq == n_w  # one tensioner drive and one top pin per warp
    xs = warps.warp_x_positions(cfg)
    assert np.allclose(np.diff(xs), cfg.pitch)
    tl, tr = warps.target_indices(cfg)
    assert xs[tl] < 0 < xs[tr]


def test_yarn_compiles_with_its_segments_and_real_mass():
    cfg = make_config().yarn
    m = yarn.build_yarn(cfg).compile()
    assert m.nbody == 1 + cfg.segments
    per_joint = 2 if cfg.joint_type == "hinge_pair" else 1
    assert m.njnt == 1 + per_joint * (cfg.segments - 1)  # one free joint + N-1 hinge pairs (or ball joints)
    # 30 mm of 1 mm wool yarn at 650 kg/m³ (fibre 1310 kg/m³, packing ~0.5) weighs 15.3 mg; scaled ×300
    assert (cfg.length, cfg.radius, cfg.density, cfg.links.mass_scale) == (0.030, 0.5e-3, 650.0, 300.0)
    assert m.body_mass[1:].sum() == pytest.approx(15.32e-6 * 300, rel=2e-3)


def test_weaver_compiles_with_every_mechanism():
    cfg = make_config()
    m = weaver.build_weaver(cfg.weaver, cfg.warp).compile()
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)}
    assert names == set(weaver.ACTUATORS)
    for body in (
        "carriage",
        "spreader",
        "spreader_jl",
        "spreader_jr",
        "finger_l_arm",
        "finger_r_arm",
        "finger_l_tip",
        "finger_r_tip",
        "pile",
    ):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body) >= 0
    # the two finger jaws share one grip drive and the spreader jaws one crank
    eqs = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, i) for i in range(m.neq)}
    assert {"finger_gear", "spreader_crank"} <= eqs


def test_scene_attaches_parts_with_prefixes_and_counts():
    cfg = make_config()
    m = build_scene(cfg).compile()
    body_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, m.nbody)]
    for prefix in ("loom/", "fell/", "yarn/", "weaver/"):
        assert any(n.startswith(prefix) for n in body_names), prefix
    parts = (
        warps.build_warps(cfg.warp).compile(),
        yarn.build_yarn(cfg.yarn).compile(),
        weaver.build_weaver(cfg.weaver, cfg.warp).compile(),
        warps.build_fell(cfg.fell, 0.02).compile(),
    )
    assert m.nbody == 1 + sum(p.nbody - 1 for p in parts)
    assert m.nu == sum(p.nu for p in parts)


def test_contact_filter_allows_only_the_intended_pairs():
    y = (YARN, YARN_AFFINITY)
    assert collide(*y, WARP, SPREADER)  # yarn–warp
    assert collide(*y, *y)  # yarn–yarn
    assert collide(*y, FELL, 0) and collide(*y, FINGER, 0) and collide(*y, PUSHER, 0)
    assert not collide(WARP, SPREADER, WARP, SPREADER)  # warps never touch each other
    assert not collide(WARP, SPREADER, FELL, 0)  # warps pass through the woven fell
    assert not collide(WARP, SPREADER, FINGER, 0)
    assert collide(SPREADER, 0, WARP, SPREADER)  # the spreader moves the warps


@pytest.mark.parametrize("tension", [15.0, 8.0])
def test_warp_tension_at_rest_is_the_configured_value(tension):
    cfg = make_config({"warp.tension": tension})
    sim = Simulator(cfg)
    sim.set_ctrl(sim.ctrl_default)
    assert sim.step(int(0.05 / sim.timestep))
    t = sim.warp_tensions()
    assert np.all(np.abs(t - tension) < 0.05 * tension), t


def test_warp_behaves_like_a_tensioned_string():
    """A side load F at mid-span deflects a string of tension T and length L by F L / (4 T)."""
    cfg = make_config()
    sim = Simulator(cfg)
    w = cfg.warp
    k = sim.target_warps[0]
    mid = w.target_segments // 2  # this link's origin (a joint) sits at mid-span
    m, d = sim.model, sim.data
    body = m.body(f"loom/w{k}_s{mid}").id
    f = 0.3
    sim.set_ctrl(sim.ctrl_default)
    for _ in range(int(0.3 / sim.timestep)):
        d.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(m, d, np.array([0.0, f, 0.0]), np.zeros(3), d.xpos[body].copy(), body, d.qfrc_applied)
        mujoco.mj_step(m, d)
    # the top pin is an equality constraint: under 15 N it gives a little (docs/explanation/numerical-crutches.md)
    top = d.site_xpos[m.site(f"loom/w{k}_top").id, 2]
    bottom = d.xpos[m.body(f"loom/w{k}_tensioner").id, 2]
    assert abs(top - w.z_top) < 2.5e-3
    a, length = d.xpos[body, 2] - bottom, top - bottom
    expected = f * a * (length - a) / (w.tension * length)  # string deflection under a point load
    assert d.xpos[body, 1] == pytest.approx(expected, rel=0.03)
