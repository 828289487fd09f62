"""Weaver end effector and the PPP arm that carries it (thesis §6.2.3–6.2.4, Fig. 6.28–6.29).

The weaver frame sits at the knot site: x = centre of the target warp pair,
y = 0 (warp sheet), z = fell + knot height. Parts, all children of the arm's
carriage:

* **PPP arm**: three prismatic joints ``arm_x/y/z`` with force-limited
  position servos; the carriage also carries the *pusher comb* (a bar in front of
  the warps and tines through the gaps) that beats the knot down onto the fell.
* **Warp spreader** (double slider crank, reduced to its outputs): carriage
  slide ``spreader_reach`` along y and two jaws ``spreader_jl/jr`` along ∓x,
  coupled by an equality (one crank drives both). Jaws touch warps only.
* **Two cylindrical knotting fingers**: each a cylindrical pair on an axis
  parallel to y through the outer gap, at x = ∓finger_axis_x: slide
  ``finger_{l,r}_slide`` then hinge ``finger_{l,r}_rot``; the gripper tip sits
  ``finger_arm`` from the axis, pointing outward at rotation 0, so it reaches
  the presented pile. The two gripper jaws ``finger_{l,r}_jaw`` are coupled by
  an equality and driven by one actuator ``finger_grip`` (the thesis's single
  wire motor with a distributing gear).
* **Pile-end gripper** (slider crank, reduced): slide ``pile_reach`` along y and
  jaw ``pile_jaw``; it grasps both tails between the warps and pulls back.

Grasping is an equality constraint switched on by the simulator when a jaw
closes within ``grip_capture`` of the yarn end (see ``knotenv.sim.simulator``).
"""

from __future__ import annotations

import math

import mujoco

from knotenv.config import WarpConfig, WeaverConfig
from knotenv.sim.common import FINGER, PUSHER, RGBA, SPREADER, add_position_actuator, collision

BOX, CAP, SPH = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE
SLIDE, HINGE = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
# Every physical quantity (mass, damping, gain, force, travel, contact geometry) is a WeaverConfig field.
# The literals left below only shape geoms that never collide (contype 0: what a viewer draws) or place sites.
# Comb footprint along y (comb_* fields): bar [-2.4, -0.6] mm, tines [-1.6, +1.6] mm. The presented pile's
# legs (y = present_y ± yarn radius = [-2.5, -1.5] mm) sit 0.69 mm inside the bar at reset (issue #11, open).
# A bar [-1.25, -0.55] mm and tines [-1.2, +1.6] mm remove it (no contact at reset, levels 0 and 1) but
# the scripted knot then blows up in tails_out (standard) and loses its knot on retract (fast).

ACTUATORS = (
    "arm_x",
    "arm_y",
    "arm_z",
    "spreader_reach",
    "spreader_open",
    "finger_l_slide",
    "finger_l_rot",
    "finger_r_slide",
    "finger_r_rot",
    "finger_grip",
    "pile_reach",
    "pile_grip",
)


def _kv(kp: float, mass: float) -> float:
    return 2.0 * math.sqrt(kp * mass)


def build_weaver(cfg: WeaverConfig, warp: WarpConfig) -> mujoco.MjSpec:
    """The weaver's MjSpec: the PPP arm carriage carrying the comb, spreader, fingers and pile-end gripper."""
    spec = mujoco.MjSpec()
    gc = 1.0 if cfg.mechanism_gravcomp else 0.0
    car = _arm(spec, cfg, gc)
    _comb(car, cfg, warp)
    _spreader(spec, car, cfg, gc)
    _fingers(spec, car, cfg, gc)
    _pile_gripper(spec, car, cfg, gc)
    return spec


def _arm(spec: mujoco.MjSpec, cfg: WeaverConfig, gc: float):
    """PPP arm: three prismatic stages with force-limited servos; returns the carriage body."""
    r, m_car = cfg.arm_range, cfg.arm_carriage_mass
    bx = spec.worldbody.add_body(name="arm_xb", gravcomp=gc)
    bx.add_joint(name="arm_x", type=SLIDE, axis=[1, 0, 0], range=[-r, r], damping=cfg.arm_damping)
    bx.add_geom(type=SPH, size=[1e-3, 0, 0], mass=m_car, contype=0, conaffinity=0, group=3)
    by = bx.add_body(name="arm_yb", gravcomp=gc)
    by.add_joint(name="arm_y", type=SLIDE, axis=[0, 1, 0], range=[-r, r], damping=cfg.arm_damping)
    by.add_geom(type=SPH, size=[1e-3, 0, 0], mass=m_car, contype=0, conaffinity=0, group=3)
    car = by.add_body(name="carriage", gravcomp=gc)
    car.add_joint(name="arm_z", type=SLIDE, axis=[0, 0, 1], range=[-r, r], damping=cfg.arm_damping)
    car.add_geom(
        name="carriage_box",
        type=BOX,
        pos=[0, -0.016, 0.03],
        size=[0.01, 0.003, 0.004],
        mass=m_car,
        rgba=RGBA["mech"],
        contype=0,
        conaffinity=0,
        group=3,
    )
    for name in ("arm_x", "arm_y", "arm_z"):
        add_position_actuator(spec, name, name, -r, r, cfg.arm_kp, _kv(cfg.arm_kp, 3 * m_car), cfg.arm_force)
    return car


def _comb(car, cfg: WeaverConfig, warp: WarpConfig):
    """Pusher comb (the beater): a bar in front of the warp sheet plus tines through the central and
    outer gaps, so it presses the whole knot (collar, wraps and tail exits) onto the fell."""
    zc = cfg.pusher_z + cfg.comb_half_height
    bar = car.add_geom(
        name="pusher_bar",
        type=BOX,
        pos=[0, cfg.comb_bar_y, zc],
        size=[warp.pitch + 0.25e-3, cfg.comb_bar_half_depth, cfg.comb_half_height],
        mass=cfg.comb_bar_mass,
        rgba=RGBA["mech"],
    )
    collision(bar, PUSHER, 0)
    for k, x in enumerate((-warp.pitch, 0.0, warp.pitch)):
        g = car.add_geom(
            name=f"pusher_tine{k}",
            type=BOX,
            pos=[x, cfg.comb_tine_y, zc],
            size=[cfg.comb_tine_half_width, cfg.comb_tine_half_depth, cfg.comb_half_height],
            mass=cfg.comb_tine_mass,
            rgba=RGBA["mech"],
        )
        collision(g, PUSHER, 0)


def _spreader(spec: mujoco.MjSpec, car, cfg: WeaverConfig, gc: float):
    """Warp spreader (double slider crank, reduced to its outputs): carriage slide and two coupled jaws."""
    m_sp = cfg.spreader_mass
    lo, hi = cfg.spreader_reach_range
    sp = car.add_body(name="spreader", pos=[0, 0, cfg.spreader_z - cfg.knot_height], gravcomp=gc)
    sp.add_joint(
        name="spreader_reach", type=SLIDE, axis=[0, 1, 0], range=[lo, hi], ref=0.0, damping=cfg.spreader_damping
    )
    sp.add_geom(
        type=BOX,
        pos=[0, -6e-3, 0],
        size=[0.6e-3, 4e-3, 0.4e-3],
        mass=m_sp,
        rgba=RGBA["spreader"],
        contype=0,
        conaffinity=0,
    )
    olo, ohi = cfg.spreader_open_range
    for side, sx in (("l", -1), ("r", 1)):
        jb = sp.add_body(name=f"spreader_j{side}", gravcomp=gc)
        jb.add_joint(
            name=f"spreader_j{side}", type=SLIDE, axis=[sx, 0, 0], range=[olo, ohi], damping=cfg.spreader_jaw_damping
        )
        g = jb.add_geom(
            name=f"spreader_jaw_{side}",
            type=CAP,
            fromto=[sx * 0.3e-3, 0, -2e-3, sx * 0.3e-3, 0, 2e-3],
            size=[0.25e-3, 0, 0],
            mass=m_sp / 4,
            rgba=RGBA["spreader"],
        )
        collision(g, SPREADER, 0)
        jb.add_geom(
            type=BOX,
            pos=[sx * 0.3e-3, -3e-3, 0],
            size=[0.2e-3, 3e-3, 0.3e-3],
            mass=m_sp / 8,
            rgba=RGBA["spreader"],
            contype=0,
            conaffinity=0,
        )
    eq = spec.add_equality(
        name="spreader_crank", type=mujoco.mjtEq.mjEQ_JOINT, name1="spreader_jr", name2="spreader_jl"
    )
    eq.data[0:5] = [0, 1, 0, 0, 0]
    eq.solref = [cfg.coupling_solref, 1.0]
    kp, f = cfg.spreader_kp, cfg.spreader_force
    add_position_actuator(spec, "spreader_reach", "spreader_reach", lo, hi, kp, _kv(kp, m_sp), f)
    add_position_actuator(spec, "spreader_open", "spreader_jl", olo, ohi, kp, _kv(kp, m_sp / 2), f)


def _fingers(spec: mujoco.MjSpec, car, cfg: WeaverConfig, gc: float):
    """Two cylindrical knotting fingers (slide then hinge on an axis parallel to y), one shared grip drive."""
    m_f = cfg.finger_mass
    slo, shi = cfg.finger_slide_range
    rlo, rhi = cfg.finger_rot_range
    tip_x, tip_z = cfg.finger_tip_dx, cfg.finger_tip_dz
    for side, sx in (("l", -1), ("r", 1)):
        fb = car.add_body(
            name=f"finger_{side}", pos=[sx * cfg.finger_axis_x, cfg.present_y, cfg.finger_axis_z], gravcomp=gc
        )
        fb.add_joint(
            name=f"finger_{side}_slide", type=SLIDE, axis=[0, 1, 0], range=[slo, shi], damping=cfg.finger_damping
        )
        fb.add_geom(
            type=CAP,
            fromto=[0, -0.012, 0, 0, -1e-3, 0],
            size=[0.4e-3, 0, 0],
            mass=m_f,
            rgba=RGBA["finger"],
            contype=0,
            conaffinity=0,
            group=3,
        )
        rb = fb.add_body(name=f"finger_{side}_arm", gravcomp=gc)
        # Left hinge about +y, right about −y: positive rotation swings both tips inward (mirror pair).
        rb.add_joint(
            name=f"finger_{side}_rot",
            type=HINGE,
            axis=[0, -sx, 0],
            range=[rlo, rhi],
            damping=cfg.finger_rot_damping,
            armature=cfg.finger_rot_armature,
        )
        tx = -sx * cfg.finger_tip_dx  # inward
        rb.add_geom(
            type=CAP,
            fromto=[0, -1e-3, 0, tx, -1e-3, tip_z],
            size=[0.3e-3, 0, 0],
            mass=m_f / 2,
            rgba=RGBA["finger"],
            contype=0,
            conaffinity=0,
        )
        tip = rb.add_body(name=f"finger_{side}_tip", pos=[tx, 0, tip_z], gravcomp=gc)
        g = tip.add_geom(
            name=f"finger_{side}_pad",
            type=SPH,
            pos=[0, -0.9e-3, 0],
            size=[cfg.finger_pad_radius, 0, 0],
            mass=m_f / 4,
            rgba=RGBA["tip"],
        )
        collision(g, FINGER, 0)
        tip.add_site(name=f"finger_{side}_grip", pos=[0, 0, 0], size=[0.3e-3, 0, 0], group=3)
        jaw = tip.add_body(name=f"finger_{side}_jawb", gravcomp=gc)  # moving jaw; the grasp acts on the tip
        jaw.add_joint(
            name=f"finger_{side}_jaw", type=SLIDE, axis=[0, 0, 1], range=[0, cfg.jaw_travel], damping=cfg.jaw_damping
        )
        jaw.add_geom(
            type=BOX,
            pos=[0, -0.5e-3, 0.45e-3],
            size=[0.3e-3, 0.3e-3, 0.1e-3],
            mass=m_f / 8,
            rgba=RGBA["tip"],
            contype=0,
            conaffinity=0,
        )
        kp = cfg.finger_kp
        add_position_actuator(
            spec, f"finger_{side}_slide", f"finger_{side}_slide", slo, shi, kp, _kv(kp, 2 * m_f), cfg.finger_force
        )
        arm2 = tip_x**2 + tip_z**2
        kr = cfg.finger_rot_kp
        add_position_actuator(
            spec, f"finger_{side}_rot", f"finger_{side}_rot", rlo, rhi, kr, _kv(kr, m_f * arm2), cfg.finger_rot_torque
        )
    eq = spec.add_equality(name="finger_gear", type=mujoco.mjtEq.mjEQ_JOINT, name1="finger_r_jaw", name2="finger_l_jaw")
    eq.data[0:5] = [0, 1, 0, 0, 0]
    eq.solref = [cfg.coupling_solref, 1.0]
    add_position_actuator(
        spec, "finger_grip", "finger_l_jaw", 0.0, cfg.jaw_travel, cfg.grip_kp, _kv(cfg.grip_kp, m_f / 2), cfg.grip_force
    )


def _pile_gripper(spec: mujoco.MjSpec, car, cfg: WeaverConfig, gc: float):
    """Pile-end gripper (slider crank, reduced): a slide along y and one wide jaw; it grasps both tails."""
    m_p = cfg.pile_mass
    plo, phi = cfg.pile_reach_range
    pb = car.add_body(name="pile", pos=[0, 0, cfg.pile_z - cfg.knot_height], gravcomp=gc)
    pb.add_joint(name="pile_reach", type=SLIDE, axis=[0, 1, 0], range=[plo, phi], damping=cfg.pile_damping)
    pb.add_geom(
        type=BOX,
        pos=[0, -5e-3, 1.2e-3],
        size=[0.5e-3, 4e-3, 0.3e-3],
        mass=m_p,
        rgba=RGBA["pile"],
        contype=0,
        conaffinity=0,
    )
    pb.add_site(name="pile_grip", pos=[0, 0, 0], size=[0.3e-3, 0, 0], group=3)
    jb = pb.add_body(name="pile_jawb", gravcomp=gc)  # moving jaw; the grasp acts on the gripper body
    jb.add_joint(name="pile_jaw", type=SLIDE, axis=[0, 0, 1], range=[0, cfg.jaw_travel], damping=cfg.jaw_damping)
    jb.add_geom(
        type=BOX,
        pos=[0, -1e-3, 0.8e-3],
        size=[cfg.pile_jaw_half_width, 1e-3, 0.2e-3],
        mass=m_p / 3,
        rgba=RGBA["pile"],
        contype=0,
        conaffinity=0,
    )
    add_position_actuator(
        spec, "pile_reach", "pile_reach", plo, phi, cfg.pile_kp, _kv(cfg.pile_kp, m_p), cfg.pile_force
    )
    add_position_actuator(
        spec, "pile_grip", "pile_jaw", 0.0, cfg.jaw_travel, cfg.grip_kp, _kv(cfg.grip_kp, m_p / 3), cfg.grip_force
    )
