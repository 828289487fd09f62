"""The weaver end effector and its PPP arm: geometry, drives and grips (thesis §6.2.3–6.2.4)."""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.configtree import F


@dataclass
class WeaverConfig:
    """Weaver end effector (thesis §6.2.4, Fig. 6.28–6.29) and the PPP arm (§6.2.3)."""

    knot_height: float = F(6e-3, 2e-3, 0.03, "height above the fell where the pile is presented, m")
    present_y: float = F(-2.0e-3, -0.01, -0.8e-3, "y of the presented pile, in front of the warps, m")
    arm_kp: float = F(5000.0, 1.0, 1e5, "PPP arm position gain, N/m")
    arm_force: float = F(
        5.0,
        0.1,
        100.0,
        "PPP arm force limit, N: the push-down force on the knot; a harder beat-up crushes the yarn between comb and "
        "fell and destabilises the solver",
    )
    arm_range: float = F(30e-3, 1e-3, 0.05, "PPP arm travel from its home, each axis, m (covers the push-down)")
    pusher_z: float = F(
        20e-3,
        0.0,
        0.03,
        "height of the comb's lower edge above the knot height, m: clear of the collar while the arm drops",
    )
    present_half_width: float = F(
        2.5e-3, 1e-3, 6e-3, "half width of the presented inverted-U pile between the outer-gap centres, m"
    )
    present_bend: float = F(1e-3, 2e-4, 3e-3, "bend radius at the corners of the presented pile, m")
    finger_axis_x: float = F(7.2e-3, 1e-3, 0.02, "|x| of each finger's rotation axis from the pair centre, m")
    finger_axis_z: float = F(6.4e-3, -0.01, 0.02, "height of the finger axes above the knot height, m")
    finger_tip_dx: float = F(4.7e-3, 0.0, 0.02, "gripper tip offset from its axis at rotation 0, inward, m")
    finger_tip_dz: float = F(6.5e-3, -0.02, 0.02, "gripper tip offset from its axis at rotation 0, upward, m")
    finger_slide_range: tuple = F((-4e-3, 4e-3), doc="finger translation along y, m")
    finger_rot_range: tuple = F((-0.5, 0.8), doc="finger rotation, rad (0 = at the presented pile ends)")
    finger_kp: float = F(1000.0, 1.0, 1e5, "finger slide position gain, N/m")
    finger_rot_kp: float = F(0.2, 1e-4, 10.0, "finger rotation gain, N·m/rad")
    finger_force: float = F(3.0, 0.1, 100.0, "finger slide force limit, N")
    spreader_z: float = F(24e-3, 5e-3, 0.045, "height of the warp spreader above the fell, m")
    spreader_reach_range: tuple = F((-8e-3, 2e-3), doc="spreader carriage y travel, m")
    spreader_open_range: tuple = F((0.0, 1.5e-3), doc="spreader jaw opening beyond closed, m")
    spreader_kp: float = F(3000.0, 1.0, 1e5, "spreader position gain, N/m")
    pile_reach_range: tuple = F((-14e-3, -1e-3), doc="pile-end gripper y travel, m")
    pile_z: float = F(16.9e-3, 2e-3, 0.04, "height of the pile-end gripper jaws above the fell, m")
    pile_kp: float = F(200.0, 1.0, 1e5, "pile-end gripper slide gain, N/m")
    grip_capture: float = F(1.5e-3, 2e-4, 5e-3, "largest tip–yarn distance at which a closing grip catches the yarn, m")
    handler_hold: float = F(
        1.0,
        0.0,
        100.0,
        "pile handler's hold on each yarn point, N (0: it never lets go): a point pulled harder is let go. A design "
        "assumption (the thesis gives no clamp force), above the at most 0.3 N the scripted knot puts on it",
    )
    pile_jaw_half_width: float = F(2.6e-3, 5e-4, 6e-3, "the pile-end gripper's jaws catch a tail within ± this in x, m")
    pile_jaw_half_height: float = F(
        2.5e-3, 5e-4, 6e-3, "the pile-end gripper's jaws catch a tail within ± this in z, m"
    )
    grip_solref: float = F(
        0.004,
        0.001,
        0.1,
        "crutch: time constant of the grip constraint, s: softer than contact, so a pinched yarn stays stable",
    )
    mechanism_gravcomp: bool = F(True, doc="the drives carry the mechanisms' weight, as a real servo holds its axis")
    # Drive data. The thesis gives the mechanism types, not their drive data (Ch. 6): these are design
    # assumptions for a small desktop weaver, chosen so each servo is critically damped (kv = 2·sqrt(kp·m)).
    arm_carriage_mass: float = F(0.05, 1e-3, 10.0, "mass of each PPP arm stage, kg")
    arm_damping: float = F(0.5, 0.0, 100.0, "viscous damping of each PPP arm slide, N·s/m")
    comb_bar_y: float = F(-1.5e-3, -5e-3, 0.0, "y of the beater comb's bar centre (in front of the warps), m")
    comb_bar_half_depth: float = F(0.9e-3, 1e-4, 3e-3, "half depth (y) of the comb bar, m")
    comb_half_height: float = F(0.5e-3, 1e-4, 3e-3, "half height (z) of the comb bar and tines, m")
    comb_tine_half_width: float = F(0.2e-3, 5e-5, 1e-3, "half width (x) of each comb tine in a warp gap, m")
    comb_tine_y: float = F(0.0, -3e-3, 3e-3, "y of the tines' centre, m")
    comb_tine_half_depth: float = F(1.6e-3, 1e-4, 4e-3, "half depth (y) of each tine, m")
    comb_bar_mass: float = F(1e-3, 1e-5, 0.1, "mass of the comb bar, kg")
    comb_tine_mass: float = F(2e-4, 1e-6, 0.1, "mass of each comb tine, kg")
    spreader_mass: float = F(5e-3, 1e-4, 0.5, "spreader carriage mass (its jaws weigh 1/4 of it each), kg")
    spreader_damping: float = F(0.05, 0.0, 10.0, "spreader carriage slide damping, N·s/m")
    spreader_jaw_damping: float = F(0.02, 0.0, 10.0, "spreader jaw slide damping, N·s/m")
    spreader_force: float = F(
        1.0,
        0.1,
        100.0,
        "spreader reach and opening force limit, N: spreading two 15 N warps by 0.4 mm at the jaws takes about 0.35 N "
        "each; a higher limit drives the 2 g jaws into the warps, whose chatter throws the legs off",
    )
    coupling_solref: float = F(
        1 / 1500,
        1e-4,
        0.1,
        "crutch: time constant of the spreader crank and finger gear couplings, s: a real linkage is rigid, so 2 × "
        "sim.timestep, the shortest MuJoCo allows; a softer one lets the undriven jaw lag behind its 15 N warp",
    )
    finger_mass: float = F(2e-3, 1e-4, 0.1, "mass of each finger's slide body (arm 1/2, pad 1/4 of it), kg")
    finger_damping: float = F(0.05, 0.0, 10.0, "finger slide damping, N·s/m")
    finger_rot_damping: float = F(2e-5, 0.0, 1e-2, "finger rotation damping, N·m·s/rad")
    finger_rot_armature: float = F(1e-7, 0.0, 1e-3, "finger rotation rotor inertia, kg·m²")
    finger_rot_torque: float = F(1.0, 1e-3, 10.0, "finger rotation torque limit, N·m")
    finger_pad_radius: float = F(0.35e-3, 5e-5, 2e-3, "radius of the finger's gripper pad (touches the yarn), m")
    jaw_travel: float = F(0.6e-3, 1e-4, 5e-3, "gripper jaw travel from closed to open, m")
    jaw_damping: float = F(1e-3, 0.0, 1.0, "gripper jaw slide damping, N·s/m")
    grip_kp: float = F(50.0, 1.0, 1e4, "gripper jaw position gain (finger and pile-end grips), N/m")
    grip_force: float = F(2.0, 0.1, 50.0, "gripper jaw force limit, N")
    pile_mass: float = F(3e-3, 1e-4, 0.5, "pile-end gripper carriage mass (its jaw weighs 1/3 of it), kg")
    pile_damping: float = F(0.05, 0.0, 10.0, "pile-end gripper slide damping, N·s/m")
    pile_force: float = F(3.0, 0.1, 100.0, "pile-end gripper reach force limit, N")
    friction: float = F(
        0.3, 0.0, 2.0, "yarn–tool friction coefficient (finger pads, pusher comb): polished metal on wool"
    )
