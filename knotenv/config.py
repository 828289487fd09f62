"""Typed dataclass configs: the single source of truth for every parameter.

YAML files in ``configs/`` and ``key=value`` overrides only *override* these
defaults. Every numeric field carries its allowed range in its metadata, and
:func:`validate` refuses a bad value before any simulation, naming the field
and the range. Units are SI throughout (m, N, s, kg).

Fields whose name or doc says *crutch* are deliberate departures from reality
made for numerical stability; ``docs/numerical-crutches.md`` explains each.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from knotenv.configtree import (
    ConfigError,
    F,
    apply_overrides,
    check_tree,
    flatten,
    load_yaml,
    overrides_from,
    parse_kv,
    to_dict,
)
from knotenv.knots import catalog

FIDELITIES = ("standard", "fast")


def _catalogued_knot(path: str, value):
    if value not in catalog.names():
        raise ConfigError(f"{path}={value!r} is not allowed; choose one of {catalog.names()}")
    return value


@dataclass
class WarpConfig:
    """The loom window: target warp pair plus neighbours (thesis §6.1, App. A)."""

    n_neighbours: int = F(2, 0, 4, "neighbour warps on each side of the target pair")
    pitch: float = F(2.5e-3, 0.63e-3, 10e-3, "warp centre spacing; 800 warps in 2 m (thesis)")
    radius: float = F(0.5e-3, 0.1e-3, 2e-3, "warp radius (cotton, ~1 mm diameter)")
    tension: float = F(15.0, 0.1, 100.0, "warp tension per warp (thesis: ~15 N)")
    break_tension: float = F(60.0, 1.0, 500.0, "tension at which the episode fails (warp break)")
    z_bottom: float = F(-0.01, -0.1, 0.0, "lower end of the simulated warp window (inside the fell)")
    z_top: float = F(0.05, 0.01, 0.3, "upper end of the simulated warp window")
    target_segments: int = F(6, 2, 40, "capsule links per target warp")
    neighbour_segments: int = F(2, 1, 40, "capsule links per neighbour warp")
    neighbour_model: str = F(
        "chain",
        choices=("chain", "static"),
        doc="speed lever: 'static' makes each neighbour warp one rigid capsule fixed to the loom (no DoF, no pin; "
        "its tension reads as warp.tension); 'chain' tensioned links like the targets (docs/speed-levers.md)",
    )
    linear_density: float = F(1e-3, 1e-5, 1e-1, "mass per length, kg/m (before mass_scale)")
    mass_scale: float = F(100.0, 1.0, 1e4, "crutch: warp link mass multiplier for stability")
    joint_damping: float = F(2e-4, 0.0, 1.0, "crutch: damping on warp link joints, N·m·s/rad")
    armature: float = F(1e-8, 0.0, 1e-3, "crutch: rotor inertia on warp joints, kg·m²")
    friction: float = F(
        0.45, 0.0, 2.0, "yarn–warp sliding friction (wool on cotton 0.3–0.6, docs/model.md); wins by contact priority"
    )


@dataclass
class YarnConfig:
    """The cut pile yarn (wool) as presented by the pile preparation system (Fig. 6.17)."""

    length: float = F(0.030, 0.015, 0.06, "cut pile length (literature: 25–35 mm per knot)")
    radius: float = F(0.5e-3, 0.1e-3, 1.5e-3, "yarn radius (~1 mm diameter wool)")
    segments: int = F(
        20, 8, 96, "capsule segments along the yarn (graded with yarn.tail_segments: 16 x 1.25 mm core chords)"
    )
    bending_stiffness: float = F(1e-8, 1e-10, 1e-4, "EI, N·m² (wool yarn: 0.1–1 cN·mm² = 1e-9–1e-8)")
    density: float = F(650.0, 50.0, 3000.0, "bulk density of the yarn, kg/m³ (wool fibre 1310, packing ~0.5)")
    mass_scale: float = F(300.0, 1.0, 1e5, "crutch: yarn mass multiplier, gravity-compensated")
    damping: float = F(2e-6, 0.0, 1e-2, "crutch: joint damping between segments, N·m·s/rad")
    armature: float = F(1e-10, 0.0, 1e-6, "crutch: rotor inertia on the yarn joints, kg·m² (calms squeezes)")
    friction: float = F(0.45, 0.05, 2.0, "yarn–yarn sliding friction (wool on wool, docs/model.md)")
    self_collision: bool = F(True, doc="yarn–yarn contact (segments > self_exclude apart)")
    self_exclude: int = F(2, 1, 8, "neighbouring segments within this index distance never collide")
    tail_segments: int = F(
        2,
        0,
        16,
        "speed lever (both fidelities: 2): segments on each free tail, the yarn beyond the middle "
        "yarn.core_length, which are longer than the core's (0: every segment the same length, yarn.length / "
        "yarn.segments). The wraps lie within about +-8.3 mm of the yarn's middle at level 2, so only the core "
        "needs the short chords a tight wrap does; with 20 segments, 16 x 1.25 mm in the core, the uniform 24's "
        "chord (docs/speed-levers.md)",
    )
    core_length: float = F(
        0.02,
        0.005,
        0.06,
        "with yarn.tail_segments > 0: length of the middle stretch of the yarn, split evenly into yarn.segments - "
        "2 * yarn.tail_segments segments; each tail, (yarn.length - core_length) / 2, into yarn.tail_segments, m",
    )
    joint_type: str = F(
        "hinge_pair",
        choices=("ball", "hinge_pair"),
        doc="speed lever (both fidelities since session 19): 'hinge_pair' joins segments by two bending hinges (no "
        "twist DoF, 1 DoF fewer per joint) instead of a ball joint. At standard with noslip always on it loosened "
        "the knot (L1 177/200, 1.41x); with noslip only for the pull (sim.noslip_phase) the knot stays tight "
        "(docs/speed-levers.md, session 19). At fast on 24 uniform segments 1.43x and 93/100, on 28 1.20x and "
        "98/100; singular at 16 segments (a wrap bends > 90 deg per joint there)",
    )


@dataclass
class FellConfig:
    """The fell: last weft plus the row of knots before, as a rigid surface."""

    z_top: float = F(0.0, -0.01, 0.01, "height of the fell surface")
    thickness: float = F(3e-3, 0.5e-3, 0.02, "fell box thickness")
    depth: float = F(6e-3, 1e-3, 0.05, "fell extent along y (front to back)")
    weft_radius: float = F(0.4e-3, 0.1e-3, 2e-3, "radius of the last weft line, drawn on the fell")
    friction: float = F(0.8, 0.0, 2.0, "yarn–fell friction (wool pile on the previous row and the cotton weft)")
    neighbour_knot: bool = F(
        False,
        doc="reserve static capsules for the previous knot of the row, two pitches to the left, placed at reset "
        "from options['neighbour_knot'] (LoomCycle turns this on; knotenv/sim/neighbour_knot.py)",
    )
    neighbour_knot_radius: float = F(
        0.4e-3,
        0.1e-3,
        2e-3,
        "radius of the neighbour knot's yarn, m: the 0.5 mm pile yarn flattened 20 % by its own beat-up (a design "
        "assumption; no source for wool's compression was found). 4 x 8 star at L1: 0.5 mm verified 27/32 at seeds "
        "0 and 1, 0.4 mm 31/32 and 30/32 (docs/loom.md)",
    )
    neighbour_knot_solref: float = F(
        0.01,
        1e-4,
        0.1,
        "contact time constant of the yarn on the neighbour knot, s: softer than the scene's 2 ms so the two "
        "wool yarns can flatten where they share the gap between pairs (docs/loom.md)",
    )
    neighbour_knot_solimp: tuple = F(
        (0.3, 0.9, 0.6e-3, 0.5, 2.0),
        doc="contact impedance of the yarn on the neighbour knot: compliant wool on wool, stiffening over 0.6 mm. "
        "Measured: the new yarn presses 0.46-0.83 mm into it at 19-63 mN (standard, L1 seeds 4, 5); with the "
        "scene's stiff values the 4 x 8 star at L1 verified 22/32 knots, with these 27/32 (docs/loom.md)",
    )


@dataclass
class WeaverConfig:
    """Weaver end effector (thesis §6.2.4, Fig. 6.28–6.29) and the PPP arm (§6.2.3)."""

    knot_height: float = F(6e-3, 2e-3, 0.03, "height above the fell where the pile is presented")
    present_y: float = F(-2.0e-3, -0.01, -0.8e-3, "y of the presented pile (in front of the warps)")
    arm_kp: float = F(5000.0, 1.0, 1e5, "PPP arm position gain, N/m")
    arm_force: float = F(5.0, 0.1, 100.0, "PPP arm force limit, N (push-down force on the knot)")
    arm_range: float = F(30e-3, 1e-3, 0.05, "PPP arm travel from its home, each axis, m (covers the push-down)")
    pusher_z: float = F(
        20e-3, 0.0, 0.03, "height of the comb's lower edge above the knot height (clear of the collar in the drop)"
    )
    present_half_width: float = F(2.5e-3, 1e-3, 6e-3, "half width of the presented inverted-U pile (outer-gap centres)")
    present_bend: float = F(1e-3, 2e-4, 3e-3, "bend radius at the corners of the presented pile")
    finger_axis_x: float = F(7.2e-3, 1e-3, 0.02, "|x| of each finger's rotation axis from the pair centre")
    finger_axis_z: float = F(6.4e-3, -0.01, 0.02, "height of the finger axes above the knot height")
    finger_tip_dx: float = F(4.7e-3, 0.0, 0.02, "gripper tip offset from the axis at rotation 0, inward")
    finger_tip_dz: float = F(6.5e-3, -0.02, 0.02, "gripper tip offset from the axis at rotation 0, upward")
    finger_slide_range: tuple = F((-4e-3, 4e-3), doc="finger translation along y, m")
    finger_rot_range: tuple = F((-0.5, 0.8), doc="finger rotation, rad (0 = at the presented pile ends)")
    finger_kp: float = F(1000.0, 1.0, 1e5, "finger slide position gain, N/m")
    finger_rot_kp: float = F(0.2, 1e-4, 10.0, "finger rotation gain, N·m/rad")
    finger_force: float = F(3.0, 0.1, 100.0, "finger slide force limit, N")
    spreader_z: float = F(24e-3, 5e-3, 0.045, "height of the warp spreader above the fell")
    spreader_reach_range: tuple = F((-8e-3, 2e-3), doc="spreader carriage y travel, m")
    spreader_open_range: tuple = F((0.0, 1.5e-3), doc="spreader jaw opening beyond closed, m")
    spreader_kp: float = F(3000.0, 1.0, 1e5, "spreader position gain, N/m")
    pile_reach_range: tuple = F((-14e-3, -1e-3), doc="pile-end gripper y travel, m")
    pile_z: float = F(16.9e-3, 2e-3, 0.04, "height of the pile-end gripper jaws above the fell")
    pile_kp: float = F(200.0, 1.0, 1e5, "pile-end gripper slide gain, N/m")
    grip_capture: float = F(1.5e-3, 2e-4, 5e-3, "max tip–yarn distance at which a closing grip catches")
    handler_hold: float = F(
        1.0,
        0.0,
        100.0,
        "pile handler's hold on each yarn point, N (0: it never lets go): a clamp whose pull exceeds it lets that "
        "point go. Design assumption (the thesis gives no clamp force); the scripted knot loads it with <= 0.3 N "
        "(standard, level 0 seed 0 and level 2 seeds 1-6), random actions with up to 1.8 N before a blow-up",
    )
    pile_jaw_half_width: float = F(2.6e-3, 5e-4, 6e-3, "pile-end gripper jaws catch a tail within ±this in x")
    pile_jaw_half_height: float = F(2.5e-3, 5e-4, 6e-3, "pile-end gripper jaws catch a tail within ±this in z")
    grip_solref: float = F(0.004, 0.001, 0.1, "crutch: grip constraint time constant (softer than contact)")
    mechanism_gravcomp: bool = F(True, doc="mechanism weights are carried by their drives")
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
        "spreader reach and opening force limits, N: spreading two 15 N warps by 0.4 mm at the jaws (18 mm "
        "above the knot) takes ~0.35 N each; at 5 N the servo drove the 2 g jaws into the warps and their "
        "chatter threw the legs off (L1, seeds 10000-10079: first half kept both wraps 75/80 at 5 N, 80/80 at 1 N)",
    )
    coupling_solref: float = F(
        1 / 1500,
        1e-4,
        0.1,
        "time constant of the spreader crank and finger gear couplings, s: a real linkage is rigid; MuJoCo's "
        "soft equality is mass-scaled, so on a 2 g jaw its default 20 ms let the undriven right jaw lag 0.7 mm "
        "behind the left (2 ms: 0.18 mm) against a 15 N warp. 2 x the standard 1/3000 s timestep, MuJoCo's "
        "smallest (it clamps shorter time constants to 2 x timestep; at 0.4 ms: 0.01 mm)",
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
    friction: float = F(0.3, 0.0, 2.0, "yarn–tool friction (finger pads, pusher comb; polished metal on wool)")


NOSLIP_PHASES = ("always", "pull")


@dataclass
class SimConfig:
    """Integrator, solver and contact settings (see docs/numerical-crutches.md)."""

    timestep: float = F(
        1 / 3000,
        2e-5,
        2e-3,
        "crutch: physics timestep, s (docs/numerical-crutches.md); 0.25 ms until session 19, when 1/3000 s with "
        "the hinge pairs and noslip for the pull only kept the knot and the loom (docs/speed-levers.md)",
    )
    frame_skip: int = F(30, 1, 1000, "physics steps per env step (control period = timestep × frame_skip)")
    integrator: str = F("implicitfast", choices=("implicitfast", "implicit", "Euler", "RK4"))
    solver: str = F("Newton", choices=("Newton", "PGS", "CG"))
    cone: str = F("elliptic", choices=("elliptic", "pyramidal"))
    iterations: int = F(
        100,
        1,
        1000,
        "solver iterations (a cap: most steps exit on sim.tolerance long before it). Room for the hard steps of "
        "the coarser steps: with 30, the 0.25 ms standard step on graded yarn left 3 of 200 scripted L1 episodes "
        "unstable, each tied with 100; no cost (1.01x interleaved); fast at 0.4 ms: random actions unstable in "
        "1-5 of 200 episodes per level with 30 / 20, none with 100 / 50 (docs/speed-levers.md)",
    )
    ls_iterations: int = F(50, 1, 1000, "line-search iterations (a cap; 20 before session 14, see sim.iterations)")
    jacobian: str = F(
        "dense",
        choices=("auto", "dense", "sparse"),
        doc="speed lever (both fidelities: dense): constraint Jacobian layout (MuJoCo's opt.jacobian; auto = "
        "sparse from 60 DoF, so sparse here). The same equations in another memory layout, only the rounding "
        "differs: dense is 1.21x less CPU per sim-s at fast (its main island holds 72-78 of 84 DoF), 1.04x at "
        "standard on its ball joints (docs/speed-levers.md)",
    )
    tolerance: float = F(
        1e-8,
        1e-12,
        1e-2,
        "solver tolerance (early exit); speed lever (standard: off; fast: 1e-5, L1 98/100 with 26 hinge-pair "
        "segments, when it was taken): 1e-5 is L1 std 1.32x, fast 1.05x (docs/speed-levers.md)",
    )
    contact_solref: float = F(0.002, 1e-4, 0.1, "crutch: stiff contact time constant of every yarn contact geom, s")
    contact_solimp: tuple = F(
        (0.99, 0.9999, 1e-4, 0.5, 2.0), doc="crutch: stiff contact impedance of every yarn contact geom"
    )
    noslip_iterations: int = F(3, 0, 100, "crutch: noslip post-solver passes (removes soft-friction creep)")
    noslip_phase: str = F(
        "pull",
        choices=NOSLIP_PHASES,
        doc="crutch: when the noslip passes run: 'always', or 'pull' = only from when the env moves the weaver "
        "clear for the pull test (clearing, settling, both pulls), where the released knot must not creep; "
        "while the weaver holds the yarn, none (MuJoCo's soft friction). Noslip is 36-59 % of standard's mj_step "
        "(docs/speed-levers.md). 'always' was standard's until session 19: it judges a neighbour knot lying on "
        "the target warps more strictly (docs/loom.md), but loosens the hinge-pair knot",
    )
    impratio: float = F(
        1.0,
        1.0,
        1000.0,
        "crutch: ratio of frictional to normal contact impedance (elliptic cones): > 1 makes friction stiffer "
        "than the normal force, so less soft-friction creep, at no cost per step (MuJoCo's default 1)",
    )
    island: bool = F(
        True,
        doc="speed lever: solve constraint islands separately; False sets mjDSBL_ISLAND: one solve is cheaper "
        "here, the main island holds most DoF (L1 std 1.05x, fast 1.01x; docs/speed-levers.md)",
    )
    max_qacc: float = F(1e7, 1e2, 1e12, "|qacc| above this counts as unstable")


@dataclass
class TaskConfig:
    """Observation, reward, termination and the pull test."""

    target: str = F("symmetric", check=_catalogued_knot, doc="the knot to tie: a name in knotenv.knots.catalog")
    time_limit: float = F(4.0, 0.5, 60.0, "episode truncation, s of sim time")
    pull_force: float = F(0.2, 0.0, 5.0, "pull test: force on each tail, N (first -y, then +z)")
    pull_duration: float = F(0.5, 0.05, 5.0, "pull test: hold time of each of the two pulls, after the ramp, s")
    pull_ramp: float = F(0.05, 0.001, 1.0, "pull test: time over which each pull force ramps up, s")
    pull_max_creep: float = F(2e-3, 1e-5, 0.1, "pull test: max knot speed at the end of each pull, m/s")
    clear_lift: float = F(5e-3, -0.02, 0.02, "before the pull the env lifts the weaver's arm to this arm_z, m")
    clear_time: float = F(0.2, 0.02, 2.0, "time the env gives the weaver to move clear and the knot to settle, s")
    seat_tolerance: float = F(2e-3, 1e-4, 0.02, "pull test: max knot displacement, m")
    max_gap: float = F(3e-4, 0.0, 5e-3, "success needs the knot tight: largest yarn–warp gap at its crossings, m")
    knot_check_every: int = F(
        16,
        1,
        50,
        "speed lever: while a grasp or the pile handler holds the yarn, the knot's class, word, tails, height and "
        "gap (reward potential, info) are observed every this many env steps, its wraps (the observation's) every "
        "step; once the yarn is free (the pull and release checks) every step, and on the episode's last step. "
        "Observations, actions and terminations do not change with it; the reward's potential moves at most k - 1 "
        "steps late. 8 (80 ms, session 13): fast env overhead ~12 % -> ~9 %; 16 (160 ms, session 18): the env's "
        "Python per fast episode -9 % more (docs/benchmarks.md); 1: every step",
    )
    seated_height: float = F(4e-3, 5e-4, 0.02, "knot counts as seated within this height above the fell")
    yarn_keypoints: int = F(9, 3, 96, "yarn centre-line keypoints in the observation")
    warp_keypoints: int = F(5, 2, 40, "keypoints per target warp in the observation")
    w_progress: float = F(1.0, 0.0, 100.0, "reward weight: change in winding progress")
    w_success: float = F(10.0, 0.0, 1000.0, "reward weight: verified knot that holds")
    w_seated: float = F(0.5, 0.0, 100.0, "reward weight: knot pushed down onto the fell")
    w_tension: float = F(0.5, 0.0, 100.0, "reward weight: penalty for warp over-tension")
    w_action: float = F(0.01, 0.0, 10.0, "reward weight: action magnitude penalty")
    w_failure: float = F(5.0, 0.0, 1000.0, "reward weight: penalty for unrecoverable failure")
    learning_obs: bool = F(False, doc="append ctrl_target, ends_to_grippers and ends_to_gap to the observation")


ACTION_MODES = ("absolute", "delta")


@dataclass
class ActionConfig:
    """How an action becomes actuator targets (:mod:`knotenv.envs.actions`).

    ``absolute``: the action is the target over each actuator's range (the scripted plans and the residual).
    ``delta``: each step moves each target by at most ``action × speed × control period``, from the home
    targets at reset, clipped to the range; an exploring policy then cannot throw a drive across its range.
    The thesis gives no drive speeds (Ch. 6): the speeds are design assumptions, each about the fastest
    target speed the scripted symmetric and asymmetric plans use, so delta mode can replay them (docs/action-modes.md).
    """

    mode: str = F("absolute", choices=ACTION_MODES, doc="absolute targets or rate-limited target steps")
    slew_limit: bool = F(False, doc="absolute mode: targets move to the commanded ones at most at the speeds below")
    arm_speed: float = F(0.12, 1e-4, 2.0, "PPP arm stages arm_x/y/z, m/s (scripted plan: up to 0.114 at level 2)")
    spreader_speed: float = F(0.1, 1e-4, 2.0, "spreader_reach and spreader_open, m/s (scripted: 0.1)")
    finger_speed: float = F(0.06, 1e-4, 2.0, "finger slides, m/s (scripted: 0.053)")
    finger_rot_speed: float = F(8.0, 0.01, 100.0, "finger rotations, rad/s (scripted: <= 7.0 at level 2)")
    pile_speed: float = F(0.14, 1e-4, 2.0, "pile_reach, m/s (scripted: up to 0.126 at level 2)")
    grip_speed: float = F(0.02, 1e-4, 1.0, "finger_grip and pile_grip jaws, m/s (scripted: 0.02)")


@dataclass
class KnotEnvConfig:
    warp: WarpConfig = field(default_factory=WarpConfig)
    yarn: YarnConfig = field(default_factory=YarnConfig)
    fell: FellConfig = field(default_factory=FellConfig)
    weaver: WeaverConfig = field(default_factory=WeaverConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    action: ActionConfig = field(default_factory=ActionConfig)


# "fast" fidelity: coarser warps, a 3.3x coarser step, the (graded, default) yarn on hinge pairs, and yarn–yarn
# contact kept (a knot whose yarn could pass through itself would not be a real knot). The knot must still verify.
# History (docs/model.md, "Fast fidelity"): at 16 yarn segments (1.9 mm chords) the knot held both pulls
# but never seated (0 % verified), at 18 it verified 9/20 at level 1, at 20 (0.2 ms) 85/100. With the
# step at 0.4 ms and the standard 24 segments it verified 92/100 at level 1 (standard: 96.5 %), 91/100 with
# the solver limits below, and runs 1.28x faster than the 20-segment 0.2 ms model (issue #12). At 0.4 ms with
# 20 segments: 81/100. Then noslip only for the pull and a 0.625 ms step: 99/100.
FAST_OVERRIDES: dict[str, Any] = {
    # (hinge-pair joints, the dense Jacobian and noslip only for the pull came from here and became both fidelities'
    # defaults in session 19. Hinge pairs: on 28 segments (60 yarn DoF instead of 75 on 24 ball joints) 1.20x less
    # CPU per sim-s, L1 98/100 (ball, 24: 99/100); on the 24 segments 1.43x but 93/100: a wrap bends too far per
    # joint for two hinges in series. Then 26 segments with solver tolerance 1e-5: 1.12x more, L1 98/100)
    # (the graded yarn, yarn.segments / yarn.tail_segments, is the default at both fidelities: on fast's hinge pairs
    # 1.34x less CPU per sim-s than 26 uniform segments and L1 100/100; uniform 20: 95/100, 18: 60/100)
    "sim.tolerance": 3e-5,  # (1e-5 until session 18: see below)
    # (the dense constraint Jacobian, MuJoCo's sparse from 60 DoF: the same equations, 1.21x less CPU per sim-s
    # at fast, interleaved, seeds 10000-10001, L1 198/200, sparse: 197/200)
    "warp.target_segments": 2,
    "warp.neighbour_segments": 1,
    # (session 18: tolerance 1e-5 -> 3e-5, target warps 3 -> 2 links, yarn.self_exclude 2 -> 3, together 1.08x less
    # CPU per sim-s (interleaved, seeds 10000-10001, both tie; alone 1.04x / 1.03x / 1.02x in session 17), L1 197/200
    # (198/200 before), L2 96/100 (93), L0 20/20, random delta actions 0/600 unstable; docs/speed-levers.md)
    "yarn.self_exclude": 3,
    # (noslip only for the pull test: 1.25x less CPU per sim-s at fast, L1 96/100, was 91/100; at standard on ball
    # joints it cost the knot 185/200 against 193/200 in session 11, on its hinge pairs none: docs/speed-levers.md)
    # with noslip off while the weaver holds the yarn, the step could grow: L1 at 0.4 / 0.5 / 0.625 / 1 ms:
    # 96 / 98 / 99 / 85 of 100 (24 ball-joint segments); 0.625 ms was 1.43x less CPU per sim-s than 0.4 ms. On the
    # 26 hinge-pair segments, 0.625 / 0.833 / 0.909 / 1 ms: 98 / 98 / 98 / 97 of 100, and 0.833 ms is 1.20x less CPU
    # per sim-s than 0.625 ms (0.909: 1.25x, 1 ms: 1.24x), soaking 0/200 unstable at levels 0-2 (docs/speed-levers.md)
    # (session 17, on the graded yarn and the dense Jacobian: 0.909 ms 1.09x less CPU per sim-s than 0.833 ms, L1
    # 198/200 as at 0.833 ms, L2 93/100 (94), L0 20/20, soak 0/600; 1 ms 1.19x but 96/100 with one unstable)
    # (session 21, on session 18's fast model: 1 ms 1.09x less CPU per sim-s than 0.909 ms, interleaved, seeds
    # 10000-10003, all tie; L1 198/200 (0.909 ms: 197/200), L2 96/100 (96/100), L0 20/20, soak 0/600 unstable)
    "sim.timestep": 1e-3,
    "sim.frame_skip": 10,  # the same 10 ms control period as standard (1/3000 s x 30)
    "weaver.coupling_solref": 2e-3,  # 2 x the step, MuJoCo's smallest (it clamps shorter time constants)
    # (the solver caps sim.iterations / sim.ls_iterations = 100 / 50, now both fidelities' defaults, came from
    # here: at 0.4 ms with 30 / 20, uniform random delta actions left 1, 3 and 5 of 200 episodes unstable at levels
    # 0-2; with 100 / 50 none)
}


def validate(cfg: KnotEnvConfig) -> KnotEnvConfig:
    """Check every field's range and the cross-field rules. Raises ConfigError."""
    check_tree(cfg)
    w, y = cfg.warp, cfg.yarn
    if w.pitch <= 2 * w.radius:
        raise ConfigError(
            f"warp.pitch={w.pitch} must exceed the warp diameter 2*warp.radius={2 * w.radius}; "
            f"allowed ({2 * w.radius}, 0.01]"
        )
    if w.z_top - w.z_bottom < 0.02:
        raise ConfigError(f"warp.z_top - warp.z_bottom must be >= 0.02 m, got {w.z_top - w.z_bottom}")
    if not (cfg.fell.z_top + cfg.weaver.knot_height < w.z_top - 0.01):
        raise ConfigError("weaver.knot_height must leave >= 10 mm of warp above the knot; lower it or raise warp.z_top")
    if y.tail_segments == 0 and y.length / y.segments < 1.5 * y.radius:
        raise ConfigError(
            f"yarn.segments={y.segments} too many for yarn.length={y.length}: segment length must be "
            f">= 1.5*yarn.radius; allowed [8, {int(y.length / (1.5 * y.radius))}]"
        )
    if y.tail_segments > 0:
        _check_graded_yarn(y)
    for name, imp in (
        ("sim.contact_solimp", cfg.sim.contact_solimp),
        ("fell.neighbour_knot_solimp", cfg.fell.neighbour_knot_solimp),
    ):
        if len(imp) != 5:
            raise ConfigError(f"{name} must have 5 numbers")
    return cfg


def _check_graded_yarn(y: YarnConfig) -> None:
    """A yarn with longer tail segments: at least 4 core segments, and no segment shorter than 1.5 * radius."""
    core = y.segments - 2 * y.tail_segments
    if core < 4:
        raise ConfigError(
            f"yarn.tail_segments={y.tail_segments} leaves {core} of yarn.segments={y.segments} for the core; "
            f"allowed [1, {(y.segments - 4) // 2}]"
        )
    if not y.core_length < y.length:
        raise ConfigError(f"yarn.core_length={y.core_length} must be shorter than yarn.length={y.length}")
    shortest = min(y.core_length / core, (y.length - y.core_length) / (2 * y.tail_segments))
    if shortest < 1.5 * y.radius:
        raise ConfigError(
            f"yarn.core_length={y.core_length} with yarn.segments={y.segments} and yarn.tail_segments="
            f"{y.tail_segments} gives a {shortest * 1e3:.2f} mm segment; each must be >= 1.5*yarn.radius "
            f"= {1.5 * y.radius * 1e3:.2f} mm"
        )


def make_config(config: str | Path | dict | KnotEnvConfig | None = None, fidelity: str = "standard") -> KnotEnvConfig:
    """Defaults, then fidelity overrides, then a YAML file path or a dict of overrides."""
    if fidelity not in FIDELITIES:
        raise ConfigError(f"fidelity={fidelity!r} is not allowed; choose one of {list(FIDELITIES)}")
    if isinstance(config, KnotEnvConfig):
        return validate(config)
    cfg = KnotEnvConfig()
    if fidelity == "fast":
        apply_overrides(cfg, FAST_OVERRIDES)
    overrides = overrides_from(config, "config (or a KnotEnvConfig)")
    env_part = overrides.get("env", overrides) if isinstance(overrides.get("env"), dict) else overrides
    apply_overrides(cfg, env_part)
    return validate(cfg)


__all__ = [
    "ACTION_MODES",
    "FIDELITIES",
    "ActionConfig",
    "ConfigError",
    "F",
    "FellConfig",
    "KnotEnvConfig",
    "SimConfig",
    "TaskConfig",
    "WarpConfig",
    "WeaverConfig",
    "YarnConfig",
    "apply_overrides",
    "flatten",
    "load_yaml",
    "make_config",
    "parse_kv",
    "to_dict",
    "validate",
]
