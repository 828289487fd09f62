"""MuJoCo model and simulator of the loom mechanisms around the knot (thesis §6.2, §6.3).

One small MjSpec holds, across the woven width (``x`` along the weft, ``y``
front to back, ``z`` up from the fell):

* **reduced warp model**: every warp of the patch (2·knots + 2·selvedge) is a
  spatial tendon from the fell through its heddle eye to the upper beam, pulled
  with the knot env's warp tension (15 N) by a constant-force actuator; the warp
  sheet's load on the heddle is therefore physics, not a number (at full shed it
  comes out at App. A's 2·15 N·cos 86° ≈ 2.1 N per warp);
* **heddle** (§6.2.1, rack and pinion): a pinion hinge coupled by two joint
  equalities to the front and back platform slides, which move in opposite
  directions; even warps pass through the front platform's eyes, odd ones the
  back's;
* **weft carrier** (§6.2.2, Fig. 6.27): a mobile robot on a slide across the loom
  in the shed, with conical wheels (mesh, for show) riding on the warps; its
  rolling resistance is ``rolling_resistance`` × App. A's vertical load per warp ×
  the warps under its wheels;
* **sley** (Fig. 6.12b–6.13): the four-bar reduced to its output rotation (swing
  hinge bringing the comb into the warp sheet) on a prismatic press; the comb
  *contacts* the weft, which slides down against its friction on the warps (App. A
  load × ``weft_friction`` per warp) and stops at the fell (its joint limit);
* **PPP arm** (§6.2.3): x and z slides carrying the weaver and the pile preparation;
* **pile preparation** (§6.2.4, Fig. 6.17): selection box of colour tubes on a slide
  (the stepper), Geneva driver and wheel (the wheel follows the exact Geneva law of
  the simulated driver angle through a stiff coupling servo, standing in for the
  pin–slot contact), knife on a slide between end stops, driven by a force
  cylinder against the pile's cutting resistance;
* **pile cutter** (§1.2): a blade carriage crossing the patch every two rows.

Every drive is a force-limited PID servo (a motor actuator whose command is
computed here each physics step) following a trapezoidal velocity profile. A
phase ends when the *simulated* joints have reached and settled at their goal
(or, for the beat-up, when the weft lies on the fell); its duration is the
simulated time that took. Mechanism weights are carried by their drives
(gravity compensation), the weft's by the warps of the shed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from knotenv.loom.config import LoomConfig

SLIDE, HINGE = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
BOX, CAP, CYL = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER
COMB_H = 0.02  # m: comb height below the swing pivot
PARK_CLEAR = 0.01  # m: the parked comb's lower edge clears the laid weft by this
ARM_Z0 = 0.02  # m: arm carriage height above the fell at working height (for show)
DRIVER_ARMATURE = 5e-6  # kg·m²: Geneva driver motor and gearbox inertia
STOP_TIMECONST = 1e-3  # s: end stops and joint limits (>= 2 timesteps)
GENEVA_CRANK = 0.006  # m: Geneva driver pin radius (the wheel radius follows from the slot count)
COLORS = {
    "warp": (0.93, 0.9, 0.82, 1),
    "mech": (0.55, 0.6, 0.68, 1),
    "heddle": (0.35, 0.5, 0.7, 1),
    "carrier": (0.8, 0.55, 0.2, 1),
    "wheel": (0.2, 0.2, 0.2, 1),
    "sley": (0.3, 0.6, 0.4, 1),
    "weft": (0.85, 0.8, 0.7, 1),
    "fell": (0.45, 0.35, 0.25, 1),
    "pile": (0.6, 0.3, 0.7, 1),
    "knife": (0.75, 0.75, 0.8, 1),
    "cutter": (0.7, 0.2, 0.2, 1),
}


class MechanismFault(RuntimeError):
    """A mechanism phase did not reach its goal in ``sim.phase_timeout`` of simulated time."""


def vertical_load_per_warp(tension: float, working_angle_deg: float) -> float:
    """App. A: a warp held at the working angle on both legs pushes with 2·T·cos(angle) (15 N, 86° → 2.1 N)."""
    return 2.0 * tension * math.cos(math.radians(working_angle_deg))


def geneva_angle(phi: float, n: int) -> tuple[float, float]:
    """Wheel angle and d(wheel)/d(driver) of an external Geneva drive with ``n`` slots.

    The driver starts in dwell at ``phi = 0``; each revolution indexes the wheel by
    2π/n, the pin being engaged for ``|phi mod 2π − π| < π/2 − π/n``.
    """
    lam = math.sin(math.pi / n)
    turns = math.floor(phi / (2 * math.pi))
    psi = phi - 2 * math.pi * turns - math.pi
    half = math.pi / 2 - math.pi / n
    base = turns * 2 * math.pi / n
    if psi <= -half:
        return base, 0.0
    if psi >= half:
        return base + 2 * math.pi / n, 0.0
    beta = math.atan2(lam * math.sin(psi), 1.0 - lam * math.cos(psi))
    dbeta = lam * (math.cos(psi) - lam) / (1.0 - 2 * lam * math.cos(psi) + lam * lam)
    return base + math.pi / n + beta, dbeta


@dataclass
class Trapezoid:
    """Trapezoidal (or triangular) velocity profile from q0 to q1."""

    q0: float
    q1: float
    vmax: float
    amax: float

    def __post_init__(self):
        d = abs(self.q1 - self.q0)
        self.sign = 1.0 if self.q1 >= self.q0 else -1.0
        if d <= self.vmax**2 / self.amax:
            self.ta = math.sqrt(d / self.amax)
            self.vp = self.amax * self.ta
            self.tc = 0.0
        else:
            self.ta = self.vmax / self.amax
            self.vp = self.vmax
            self.tc = (d - self.vmax * self.ta) / self.vmax
        self.duration = 2 * self.ta + self.tc

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Position, velocity and acceleration of the profile at time ``t``."""
        a, ta, tc, vp = self.amax, self.ta, self.tc, self.vp
        if t <= 0:
            return self.q0, 0.0, 0.0
        if t >= self.duration:
            return self.q1, 0.0, 0.0
        if t < ta:
            s, v, acc = 0.5 * a * t * t, a * t, a
        elif t < ta + tc:
            s, v, acc = 0.5 * a * ta * ta + vp * (t - ta), vp, 0.0
        else:
            tr = self.duration - t
            s, v, acc = abs(self.q1 - self.q0) - 0.5 * a * tr * tr, a * tr, -a
        return self.q0 + self.sign * s, self.sign * v, self.sign * acc


@dataclass
class Servo:
    name: str
    qadr: int
    dadr: int
    act: int
    mass: float  # effective inertia seen by the drive (kg or kg·m²)
    limit: float  # force / torque limit
    vmax: float
    amax: float
    tol: float


@dataclass
class PhaseRecord:
    mechanism: str
    phase: str
    start: float  # s, mechanism-model clock
    duration: float  # s


# ------------------------------------------------------------------------------------------ builders
class Geometry:
    """Where everything is across the patch: warp x, knot pair centres, park positions."""

    def __init__(self, lc: LoomConfig, knots: int, pitch: float):
        self.knots = knots
        self.pitch = pitch
        self.n_warps = 2 * knots + 2 * lc.loom.selvedge_warps
        self.warp_x = (np.arange(self.n_warps) - (self.n_warps - 1) / 2) * pitch
        self.half_width = (self.n_warps - 1) / 2 * pitch  # outermost warp centre
        self.selvedge = lc.loom.selvedge_warps
        self.shed_open = lc.loom.heddle_z * math.tan(math.radians(90.0 - lc.loom.working_angle))
        self.carrier_park = self.half_width + lc.weft.park_margin
        self.cutter_park = self.half_width + lc.weft.park_margin

    def pair_x(self, k: int) -> float:
        """Centre of the knot pair (2k, 2k+1) of the patch (warps counted inside the selvedges)."""
        j = self.selvedge + 2 * k
        return float(0.5 * (self.warp_x[j] + self.warp_x[j + 1]))


def _frustum_mesh(spec: mujoco.MjSpec, name: str, r_big: float, r_small: float, length: float, n: int = 16):
    """A conical wheel (frustum along the mesh z axis)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    big = np.stack([r_big * np.cos(a), r_big * np.sin(a), np.full(n, -length / 2)], 1)
    small = np.stack([r_small * np.cos(a), r_small * np.sin(a), np.full(n, length / 2)], 1)
    mesh = spec.add_mesh(name=name)
    mesh.uservert = np.concatenate([big, small]).ravel().tolist()


def _servo_joint(body, name: str, jtype, axis, rng=None, damping: float = 0.0, frictionloss: float = 0.0):
    j = body.add_joint(name=name, type=jtype, axis=axis, damping=damping, frictionloss=frictionloss)
    if rng is not None:
        j.range = list(rng)
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.solref_limit = [STOP_TIMECONST, 1.0]  # hard end stops
        j.solimp_limit = [0.99, 0.9999, 1e-4, 0.5, 2.0]
    return j


def _motor(spec: mujoco.MjSpec, joint: str, limit: float):
    """A force-limited position servo; its gains are set from the drive's inertia by :class:`LoomMechanisms`.

    The PD part runs inside MuJoCo (so the damping is integrated implicitly); the
    simulator adds the integral and velocity feed-forward terms through the command.
    """
    act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=1.0, kv=0.0)
    act.ctrllimited = False
    act.forcelimited = True
    act.forcerange = [-limit, limit]


def add_heddle_and_warps(spec, lc: LoomConfig, g: Geometry, tension: float):
    """Rack-and-pinion heddle and the warps as constant-tension tendons through its eyes."""
    h, lf = lc.heddle, lc.loom
    w = spec.worldbody
    r = h.pinion_radius
    pin = w.add_body(name="heddle/pinion_b", pos=[-g.half_width - 0.03, 0, lf.heddle_z], gravcomp=1)
    jp = _servo_joint(pin, "heddle/pinion", HINGE, [1, 0, 0], damping=1e-3)
    jp.armature = h.pinion_inertia
    pin.add_geom(type=CYL, fromto=[-0.004, 0, 0, 0.004, 0, 0], size=[r, 0, 0], mass=0.05, rgba=COLORS["heddle"])
    span = g.half_width + 0.035
    platforms = {}
    for side, sy in (("front", -1), ("back", 1)):
        b = platforms[side] = w.add_body(name=f"heddle/{side}_b", pos=[0, 0, lf.heddle_z], gravcomp=1)
        _servo_joint(b, f"heddle/{side}", SLIDE, [0, 1, 0], damping=0.5)
        b.add_geom(
            type=BOX,
            pos=[0, sy * 0.006, sy * 0.004],
            size=[span, 0.002, 0.003],
            mass=h.platform_mass,
            rgba=COLORS["heddle"],
        )
        b.add_geom(
            type=BOX,
            pos=[-span + 0.005, sy * 0.006, sy * 0.004 + 0.004],
            size=[0.01, 0.002, 0.001],
            mass=1e-3,
            rgba=COLORS["mech"],
        )  # rack teeth (for show)
        # The rack follows the pinion: front = -r·θ, back = +r·θ (opposite directions, §6.2.1).
        eq = spec.add_equality(
            name=f"heddle/rack_{side}", type=mujoco.mjtEq.mjEQ_JOINT, name1=f"heddle/{side}", name2="heddle/pinion"
        )
        eq.data[0:5] = [0, sy * r, 0, 0, 0]
        eq.solref = [2 * lc.sim.timestep, 1.0]  # stiff gear mesh
        eq.solimp = [0.99, 0.9999, 1e-4, 0.5, 2.0]
    for j, x in enumerate(g.warp_x):
        side = "front" if j % 2 == 0 else "back"
        sy = -1 if side == "front" else 1
        w.add_site(name=f"warp/w{j}_fell", pos=[x, 0, 0], size=[2e-4, 0, 0])
        w.add_site(name=f"warp/w{j}_beam", pos=[x, 0, lf.beam_z], size=[2e-4, 0, 0])
        pb = platforms[side]
        pb.add_site(name=f"warp/w{j}_eye", pos=[x, 0, 0], size=[3e-4, 0, 0])
        pb.add_geom(
            type=BOX,
            pos=[x, sy * 0.003, sy * 0.002],
            size=[1e-4, 0.003, 1e-4],
            mass=1e-5,
            rgba=COLORS["mech"],
            contype=0,
            conaffinity=0,
        )  # heddle wire (for show)
        t = spec.add_tendon(name=f"warp/w{j}", rgba=COLORS["warp"], width=4e-4)
        for s in ("fell", "eye", "beam"):
            t.wrap_site(f"warp/w{j}_{s}")
        a = spec.add_actuator(name=f"warp/w{j}_tension", target=f"warp/w{j}", trntype=mujoco.mjtTrn.mjTRN_TENDON)
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.gainprm[0] = 0.0
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        a.biasprm[0:3] = [-tension, 0.0, 0.0]  # constant pull: the warp tension
    _motor(spec, "heddle/pinion", h.torque)


def add_weft_carrier(spec, lc: LoomConfig, g: Geometry, load_per_warp: float):
    wc = lc.weft
    rr = wc.rolling_resistance * load_per_warp * wc.footprint_warps
    b = spec.worldbody.add_body(name="weft/carrier_b", pos=[0, 0, wc.insertion_z], gravcomp=1)
    lim = g.carrier_park + 0.05
    _servo_joint(b, "weft/carrier", SLIDE, [1, 0, 0], rng=(-lim, lim), damping=0.1, frictionloss=rr)
    b.add_geom(type=BOX, size=[0.012, 0.004, 0.003], mass=wc.carrier_mass, rgba=COLORS["carrier"])
    b.add_geom(
        type=CYL, fromto=[0, 0, 0.003, 0, 0, 0.007], size=[0.002, 0, 0], mass=1e-3, rgba=COLORS["weft"]
    )  # weft holder
    # Conical wheels (Fig. 6.10a: conical so they ride on the inclined warps), geometry for show.
    length = 0.004
    _frustum_mesh(spec, "weft/cone", wc.wheel_radius, 0.6 * wc.wheel_radius, length)
    for k, (x, y) in enumerate(((-0.009, -0.006), (0.009, -0.006), (-0.009, 0.006), (0.009, 0.006))):
        b.add_geom(
            name=f"weft/wheel{k}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname="weft/cone",
            pos=[x, y, 0],
            euler=[math.pi / 2 if y < 0 else -math.pi / 2, 0, 0],
            mass=5e-3,
            rgba=COLORS["wheel"],
            contype=0,
            conaffinity=0,
        )
    _motor(spec, "weft/carrier", wc.force)


def add_sley(spec, lc: LoomConfig, g: Geometry, load_per_warp: float):
    s, wc = lc.sley, lc.weft
    w = spec.worldbody
    park = wc.insertion_z + s.weft_radius + PARK_CLEAR
    press = w.add_body(name="sley/press_b", pos=[0, 0, COMB_H], gravcomp=1)
    _servo_joint(press, "sley/press", SLIDE, [0, 0, 1], rng=(-0.01, park + 0.02), damping=0.5)
    press.add_geom(
        type=BOX, pos=[0, 0, 0.002], size=[g.half_width + 0.01, 0.003, 0.002], mass=s.mass, rgba=COLORS["sley"]
    )
    comb = press.add_body(name="sley/comb_b", gravcomp=1)
    _servo_joint(comb, "sley/swing", HINGE, [1, 0, 0], rng=(-0.1, s.swing_angle + 0.2), damping=1e-3)
    cg = comb.add_geom(
        name="sley/comb",
        type=BOX,
        pos=[0, 0, -COMB_H / 2],
        size=[g.half_width + 0.005, 0.0006, COMB_H / 2],
        mass=0.2 * s.mass,
        rgba=COLORS["sley"],
        solref=[0.002, 1.0],
        friction=[0.3, 0.005, 1e-4],
    )
    cg.contype, cg.conaffinity = 1, 0
    drag = s.weft_friction * load_per_warp * g.n_warps
    weft = w.add_body(name="sley/weft_b", pos=[0, 0, 0], gravcomp=1)  # it lies on the shed's lower warps
    _servo_joint(
        weft,
        "sley/weft",
        SLIDE,
        [0, 0, 1],
        rng=(s.weft_radius, wc.insertion_z + 0.005),
        damping=0.05,
        frictionloss=drag,
    )
    wg = weft.add_geom(
        name="sley/weft",
        type=CAP,
        fromto=[-g.half_width - 0.004, 0, 0, g.half_width + 0.004, 0, 0],
        size=[s.weft_radius, 0, 0],
        mass=s.weft_mass,
        rgba=COLORS["weft"],
        solref=[0.002, 1.0],
    )
    wg.contype, wg.conaffinity = 0, 1
    w.add_geom(
        name="fell",
        type=BOX,
        pos=[0, 0, -0.005],
        size=[g.half_width + 0.01, 0.006, 0.005],
        mass=0,
        rgba=COLORS["fell"],
        contype=0,
        conaffinity=0,
    )
    _motor(spec, "sley/press", s.force)
    _motor(spec, "sley/swing", s.force * COMB_H)


def add_arm_and_pile_prep(spec, lc: LoomConfig, g: Geometry, palette_size: int):
    a, p = lc.arm, lc.pile
    bx = spec.worldbody.add_body(name="arm/x_b", pos=[0, -0.03, ARM_Z0], gravcomp=1)
    _servo_joint(bx, "arm/x", SLIDE, [1, 0, 0], damping=1.0)
    bx.add_geom(type=BOX, pos=[0, -0.01, 0.03], size=[0.006, 0.006, 0.006], mass=0.5 * a.mass, rgba=COLORS["mech"])
    bz = bx.add_body(name="arm/z_b", gravcomp=1)
    _servo_joint(bz, "arm/z", SLIDE, [0, 0, 1], damping=1.0)
    bz.add_geom(type=BOX, pos=[0, 0.01, 0.0], size=[0.006, 0.01, 0.004], mass=0.5 * a.mass, rgba=COLORS["mech"])
    # Pile preparation on the weaver (Fig. 6.17): tubes box, Geneva-indexed handler, knife.
    box = bz.add_body(name="pile/box_b", pos=[0, -0.005, 0.02], gravcomp=1)
    _servo_joint(box, "pile/box", SLIDE, [1, 0, 0], rng=(-p.tube_pitch, palette_size * p.tube_pitch), damping=0.2)
    for i in range(palette_size):
        x = -i * p.tube_pitch
        box.add_geom(
            type=CYL,
            fromto=[x, 0, 0, x, 0, 0.016],
            size=[0.003, 0, 0],
            mass=p.box_mass / palette_size,
            rgba=COLORS["pile"],
        )
    drv = bz.add_body(name="pile/driver_b", pos=[0.02, 0.0, 0.01], gravcomp=1)
    jd = _servo_joint(drv, "pile/driver", HINGE, [0, 1, 0], damping=1e-4)
    jd.armature = DRIVER_ARMATURE  # motor and gear inertia
    drv.add_geom(
        type=CYL, fromto=[0, -0.001, 0, 0, 0.001, 0], size=[GENEVA_CRANK, 0, 0], mass=0.005, rgba=COLORS["mech"]
    )
    drv.add_geom(
        type=CYL,
        fromto=[GENEVA_CRANK, -0.003, 0, GENEVA_CRANK, 0.001, 0],
        size=[0.0006, 0, 0],
        mass=1e-4,
        rgba=COLORS["knife"],
    )  # drive pin
    whl = bz.add_body(
        name="pile/wheel_b", pos=[0.02 + GENEVA_CRANK / math.sin(math.pi / p.handlings), 0.0, 0.01], gravcomp=1
    )
    jw = _servo_joint(whl, "pile/wheel", HINGE, [0, 1, 0], damping=1e-5)
    jw.armature = p.wheel_inertia  # the handler with its piles
    r_w = GENEVA_CRANK / math.tan(math.pi / p.handlings)
    whl.add_geom(type=CYL, fromto=[0, -0.001, 0, 0, 0.001, 0], size=[r_w, 0, 0], mass=0.005, rgba=COLORS["pile"])
    for k in range(p.handlings):
        ang = 2 * math.pi * k / p.handlings
        whl.add_geom(
            type=BOX,
            pos=[0.8 * r_w * math.cos(ang), -0.0012, 0.8 * r_w * math.sin(ang)],
            size=[0.0008, 0.0002, 0.0008],
            mass=1e-5,
            rgba=COLORS["mech"],
        )  # handlings (for show)
    kn = bz.add_body(name="pile/knife_b", pos=[0, -0.012, 0.03], gravcomp=1)
    # A force cylinder between two end stops; its damping sets the free speed (knife_speed).
    _servo_joint(
        kn,
        "pile/knife",
        SLIDE,
        [0, 0, -1],
        rng=(0.0, p.knife_stroke),
        damping=p.knife_force / p.knife_speed,
        frictionloss=p.cut_force,
    )
    kn.add_geom(type=BOX, size=[0.006, 0.0003, 0.002], mass=p.knife_mass, rgba=COLORS["knife"])
    _motor(spec, "arm/x", a.force)
    _motor(spec, "arm/z", a.force)
    _motor(spec, "pile/box", p.box_force)
    _motor(spec, "pile/driver", p.driver_torque)
    _motor(spec, "pile/wheel", 1e3 * p.wheel_inertia * (2 * math.pi * lc.sim.coupling_hz) ** 2)
    act = spec.add_actuator(name="pile/knife", target="pile/knife", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.gainprm[0] = 1.0  # force = command (±knife_force)
    act.ctrllimited = True
    act.ctrlrange = [-p.knife_force, p.knife_force]


def add_pile_cutter(spec, lc: LoomConfig, g: Geometry, knots: int):
    c = lc.cutter
    b = spec.worldbody.add_body(name="cutter/blade_b", pos=[0, -0.008, 0.008], gravcomp=1)
    lim = g.cutter_park + 0.05
    _servo_joint(
        b, "cutter/blade", SLIDE, [1, 0, 0], rng=(-lim, lim), damping=0.1, frictionloss=c.cut_force_per_knot * knots
    )
    b.add_geom(type=BOX, size=[0.004, 0.004, 0.0005], mass=c.mass, rgba=COLORS["cutter"])
    _motor(spec, "cutter/blade", c.force)


def build_loom(lc: LoomConfig, knots: int, pitch: float, tension: float, palette_size: int) -> mujoco.MjSpec:
    g = Geometry(lc, knots, pitch)
    spec = mujoco.MjSpec()
    spec.modelname = "loom_mechanisms"
    spec.compiler.degree = False  # every angle here is in radians
    spec.default.geom.contype = 0  # only the comb and the weft touch (set on those two geoms)
    spec.default.geom.conaffinity = 0
    spec.option.timestep = lc.sim.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.stat.center = [0, 0, 0.06]
    spec.stat.extent = max(0.2, 2 * g.half_width)
    spec.visual.global_.offwidth = 960
    spec.visual.global_.offheight = 720
    spec.worldbody.add_light(pos=[0, -0.5, 0.6], dir=[0, 1, -1], diffuse=[0.8, 0.8, 0.8])
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    tex = spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.95, 0.95, 0.97],
        rgb2=[0.75, 0.78, 0.82],
        width=64,
        height=64,
    )
    del tex
    load = vertical_load_per_warp(tension, lc.loom.working_angle)
    add_heddle_and_warps(spec, lc, g, tension)
    add_weft_carrier(spec, lc, g, load)
    add_sley(spec, lc, g, load)
    add_arm_and_pile_prep(spec, lc, g, palette_size)
    add_pile_cutter(spec, lc, g, knots)
    spec.worldbody.add_camera(name="loom", pos=[0.05, -0.45, 0.25], xyaxes=[1, -0.1, 0, 0.05, 0.4, 0.9], fovy=40)
    return spec


# ------------------------------------------------------------------------------------------ simulator
class LoomMechanisms:
    """Runs the mechanism phases; every duration is simulated time until the goal is reached."""

    def __init__(self, lc: LoomConfig, knots: int, pitch: float, tension: float, palette_size: int):
        self.lc = lc
        self.geo = Geometry(lc, knots, pitch)
        self.tension = tension
        self.palette_size = palette_size
        self.load_per_warp = vertical_load_per_warp(tension, lc.loom.working_angle)
        self.spec = build_loom(lc, knots, pitch, tension, palette_size)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self._make_servos()
        self.log: list[PhaseRecord] = []
        self.loads: dict[str, float] = {}
        self.last_trace: dict[str, np.ndarray] = {}
        self.reset()

    # ---------------------------------------------------------------- setup
    def _make_servos(self):
        lc, m = self.lc, self.model
        h, wc, s, a, p, c = lc.heddle, lc.weft, lc.sley, lc.arm, lc.pile, lc.cutter
        r = h.pinion_radius
        rev = 2 * math.pi
        spec = {  # name: (limit, vmax, amax, tolerance) in joint units
            "heddle/pinion": (h.torque, h.speed / r, h.accel / r, h.tolerance / r),
            "weft/carrier": (wc.force, wc.speed, wc.accel, wc.tolerance),
            "sley/press": (s.force, s.speed, s.accel, s.tolerance),
            "sley/swing": (s.force * COMB_H, s.swing_speed, s.swing_accel, 0.01),
            "arm/x": (a.force, a.speed, a.accel, a.tolerance),
            "arm/z": (a.force, a.speed, a.accel, a.tolerance),
            "pile/box": (p.box_force, p.box_speed, p.box_accel, p.tolerance),
            "pile/driver": (p.driver_torque, p.driver_speed * rev, p.driver_accel * rev, p.angle_tolerance),
            "pile/wheel": (1e3 * p.wheel_inertia * (rev * lc.sim.coupling_hz) ** 2, 1e9, 1e9, p.angle_tolerance),
            "cutter/blade": (c.force, c.speed, c.accel, c.tolerance),
        }
        # Inertia each drive sees: the mass-matrix diagonal at home (armature included); the
        # pinion also moves both racks through the gear equalities.
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        inertia = {}
        for name in spec:
            dof = m.jnt_dofadr[m.joint(name).id]
            inertia[name] = float(full[dof, dof])
        for side in ("front", "back"):
            dof = m.jnt_dofadr[m.joint(f"heddle/{side}").id]
            inertia["heddle/pinion"] += float(full[dof, dof]) * r**2
        self.servos: list[Servo] = []
        for name, (lim, vmax, amax, tol) in spec.items():
            j = m.joint(name).id
            self.servos.append(
                Servo(
                    name,
                    int(m.jnt_qposadr[j]),
                    int(m.jnt_dofadr[j]),
                    m.actuator(name).id,
                    inertia[name],
                    lim,
                    vmax,
                    amax,
                    tol,
                )
            )
        self.index = {sv.name: i for i, sv in enumerate(self.servos)}
        n = len(self.servos)
        w = np.full(n, 2 * math.pi * lc.sim.servo_hz)
        w[self.index["pile/wheel"]] = 2 * math.pi * lc.sim.coupling_hz
        mass = np.array([sv.mass for sv in self.servos])
        self.mass = mass
        self.damping = np.array([m.dof_damping[sv.dadr] for sv in self.servos])  # known viscous friction
        self.kp = mass * w**2
        self.kv = 2.0 * mass * w
        self.ki = self.kp * w / 4.0  # the integral removes the static load error (warps, friction)
        self.limit = np.array([sv.limit for sv in self.servos])
        self.qadr = np.array([sv.qadr for sv in self.servos])
        self.dadr = np.array([sv.dadr for sv in self.servos])
        self.acts = np.array([sv.act for sv in self.servos])
        m.actuator_gainprm[self.acts, 0] = self.kp
        m.actuator_biasprm[self.acts, 0] = 0.0
        m.actuator_biasprm[self.acts, 1] = -self.kp
        m.actuator_biasprm[self.acts, 2] = -self.kv
        self.weft_q = m.jnt_qposadr[m.joint("sley/weft").id]
        self.weft_d = m.jnt_dofadr[m.joint("sley/weft").id]
        self._wheel, self._driver = self.index["pile/wheel"], self.index["pile/driver"]
        self.knife_act = m.actuator("pile/knife").id

    def reset(self):
        """Heddle neutral, carrier and cutter parked left, sley up and swung out, weft on the fell, arm at pair 0."""
        m, d, g, lc = self.model, self.data, self.geo, self.lc
        mujoco.mj_resetData(m, d)
        home = {
            "weft/carrier": -g.carrier_park,
            "cutter/blade": -g.cutter_park,
            "sley/swing": lc.sley.swing_angle,
            "sley/press": self.press_park,
            "arm/x": g.pair_x(0),
            "pile/box": 0.5 * lc.pile.tube_pitch,
        }
        self.ref = np.zeros(len(self.servos))
        for name, v in home.items():
            self.ref[self.index[name]] = v
        d.qpos[self.qadr] = self.ref
        d.qpos[self.weft_q] = lc.sley.weft_radius
        d.ctrl[:] = 0.0
        self.refd = np.zeros_like(self.ref)
        self.refdd = np.zeros_like(self.ref)
        self.integ = np.zeros_like(self.ref)
        self.knife_cmd = -self.lc.pile.knife_force  # held open on its stop
        self.carrier_side = -1
        self.cutter_side = -1
        self.log.clear()
        self.loads.clear()
        mujoco.mj_forward(m, d)

    @property
    def press_park(self) -> float:
        return self.lc.weft.insertion_z + self.lc.sley.weft_radius + PARK_CLEAR

    @property
    def time(self) -> float:
        return float(self.data.time)

    def q(self, joint: str) -> float:
        """Simulated position of any joint of the model (m or rad)."""
        return float(self.data.qpos[self.model.jnt_qposadr[self.model.joint(joint).id]])

    def qd(self, joint: str) -> float:
        return float(self.data.qvel[self.model.jnt_dofadr[self.model.joint(joint).id]])

    def actuator_force(self, name: str) -> float:
        return float(self.data.actuator_force[self.servos[self.index[name]].act])

    # ---------------------------------------------------------------- core loop
    def _control(self):
        d = self.data
        # The Geneva wheel follows the simulated driver through the pin–slot law.
        phi = float(d.qpos[self.qadr[self._driver]])
        beta, dbeta = geneva_angle(phi, self.lc.pile.handlings)
        self.ref[self._wheel] = beta
        self.refd[self._wheel] = dbeta * float(d.qvel[self.dadr[self._driver]])
        e = self.ref - d.qpos[self.qadr]
        dt = self.model.opt.timestep
        self.integ = np.clip(self.integ + e * dt, -self.limit / self.ki, self.limit / self.ki)
        # MuJoCo applies kp·(ctrl − q) − kv·q̇ (clamped to the force limit); shifting the command
        # adds the feed-forward kv·q̇_ref + I·q̈_ref and the integral ki·∫e.
        ff = (self.kv + self.damping) * self.refd + self.mass * self.refdd + self.ki * self.integ
        d.ctrl[self.acts] = self.ref + ff / self.kp
        d.ctrl[self.knife_act] = self.knife_cmd

    def move(
        self,
        mechanism: str,
        phase: str,
        goals: dict[str, float],
        until: Callable[[], bool] | None = None,
        settle: tuple[str, ...] | None = None,
        trace: tuple[str, ...] = (),
    ) -> float:
        """Drive ``goals`` (servo → target) along trapezoidal profiles until reached; return the sim time taken.

        ``settle``: the servos that must settle at their goal (default all of ``goals``);
        ``until``: an extra condition on the simulated state (e.g. the weft at the fell).
        The goal ``"pile/knife"`` (0 = open stop, ``knife_stroke`` = closed stop) switches the
        knife cylinder instead of a servo.
        """
        m, d = self.model, self.data
        goals = dict(goals)
        knife_goal = goals.pop("pile/knife", None)
        idx = [self.index[k] for k in goals]
        profiles = [
            Trapezoid(float(self.ref[i]), float(v), self.servos[i].vmax, self.servos[i].amax)
            for i, v in zip(idx, goals.values(), strict=True)
        ]
        self.integ[idx] = 0.0
        must = [self.index[k] for k in (goals if settle is None else settle)]
        if "pile/driver" in goals:
            must.append(self._wheel)
        goal_of = dict(zip(idx, goals.values(), strict=True))
        conds = [until] if until is not None else []
        if knife_goal is not None:
            f = self.lc.pile.knife_force
            self.knife_cmd = f if knife_goal > 0.5 * self.lc.pile.knife_stroke else -f
            conds.append(lambda: self._knife_at(knife_goal))
        t_end = max((p.duration for p in profiles), default=0.0)
        t0 = d.time
        timeout = self.lc.sim.phase_timeout
        rate = self.lc.sim.settle_rate
        names = tuple(trace)
        rows: list[list[float]] = []
        while True:
            t = d.time - t0
            for i, p in zip(idx, profiles, strict=True):
                self.ref[i], self.refd[i], self.refdd[i] = p(t)
            self._control()
            mujoco.mj_step(m, d)
            if names:
                rows.append([d.time - t0, *(self.q(n) for n in names)])
            t = d.time - t0
            if t >= t_end and self._settled(must, goal_of, rate) and all(c() for c in conds):
                break
            if t > t_end + timeout:
                state = ", ".join(
                    f"{self.servos[i].name}={d.qpos[self.qadr[i]]:.5g} (goal {goal_of.get(i, self.ref[i]):.5g})"
                    for i in must
                )
                if knife_goal is not None:
                    state += f", pile/knife={self.q('pile/knife'):.5g} (goal {knife_goal:.5g})"
                raise MechanismFault(
                    f"{mechanism}: {phase} did not reach its goal within sim.phase_timeout={timeout} s ({state})"
                )
        for i, v in goal_of.items():  # hold the goal from now on
            self.ref[i], self.refd[i], self.refdd[i] = v, 0.0, 0.0
        if names:
            arr = np.asarray(rows)
            self.last_trace = {"t": arr[:, 0], **{n: arr[:, k + 1] for k, n in enumerate(names)}}
        dur = float(d.time - t0)
        self.log.append(PhaseRecord(mechanism, phase, float(t0), dur))
        return dur

    def _knife_at(self, goal: float) -> bool:
        """The knife rests on the stop of ``goal`` (closed: at or beyond the stroke; open: at or below 0)."""
        p = self.lc.pile
        q = self.q("pile/knife")
        there = q >= p.knife_stroke - p.tolerance if goal > 0.5 * p.knife_stroke else q <= p.tolerance
        return there and abs(self.qd("pile/knife")) <= p.tolerance * self.lc.sim.settle_rate

    def _settled(self, must, goal_of, rate) -> bool:
        d = self.data
        for i in must:
            sv = self.servos[i]
            goal = goal_of.get(i, self.ref[i])
            if abs(d.qpos[sv.qadr] - goal) > sv.tol or abs(d.qvel[sv.dadr]) > sv.tol * rate:
                return False
        return True

    # ---------------------------------------------------------------- phases (thesis work order, Fig. 6.26)
    def shed(self, sense: int, phase: str, trace: bool = False) -> float:
        """Heddle to ``sense`` = +1 (shed), -1 (counter-shed) or 0 (closed, warps in one plane)."""
        r, tol = self.lc.heddle.pinion_radius, self.lc.heddle.tolerance
        y = sense * self.geo.shed_open

        def platforms_there() -> bool:  # the shed itself (platform positions), not just the motor angle
            return abs(self.q("heddle/front") + y) <= tol and abs(self.q("heddle/back") - y) <= tol

        dur = self.move(
            "heddle",
            phase,
            {"heddle/pinion": y / r},
            until=platforms_there,
            trace=("heddle/front", "heddle/back") if trace else (),
        )
        if sense != 0:
            # What the warps push on the platforms at full shed, per warp (App. A: 2·T·cos(working angle)).
            d, m = self.data, self.model
            f = sum(abs(d.qfrc_actuator[m.jnt_dofadr[m.joint(f"heddle/{k}").id]]) for k in ("front", "back"))
            self.loads["heddle_force_per_warp"] = float(f) / self.geo.n_warps
            self.loads["heddle_torque"] = abs(self.actuator_force("heddle/pinion"))
        return dur

    def weft_pass(self, phase: str, trace: bool = False) -> float:
        """The carrier crosses the shed from its park side to the other, laying the weft."""
        if self.carrier_side < 0:  # a new pick goes into the shed at the insertion height
            self.data.qpos[self.weft_q] = self.lc.weft.insertion_z
            self.data.qvel[self.weft_d] = 0.0
        goal = -self.carrier_side * self.geo.carrier_park
        dur = self.move("weft", phase, {"weft/carrier": goal}, trace=("weft/carrier",) if trace else ())
        self.carrier_side = -self.carrier_side
        return dur

    def weft_at_fell(self) -> bool:
        return self.q("sley/weft") - self.lc.sley.weft_radius <= self.lc.sley.tolerance

    def beat_up(self, trace: bool = False) -> float:
        """Swing the comb in, press the weft onto the fell, lift and swing out (one sley cycle)."""
        s = self.lc.sley
        t = self.move("sley", "swing in", {"sley/swing": 0.0})
        target = 2 * s.weft_radius - s.overtravel  # comb edge below the top of the weft lying on the fell
        t += self.move(
            "sley",
            "beat-up",
            {"sley/press": target},
            until=self.weft_at_fell,
            settle=(),
            trace=("sley/press", "sley/weft") if trace else (),
        )
        self.loads["beat_force"] = abs(self.actuator_force("sley/press"))
        t += self.move("sley", "lift", {"sley/press": self.press_park})
        t += self.move("sley", "swing out", {"sley/swing": s.swing_angle})
        return t

    def arm_to_pair(self, k: int, trace: bool = False) -> float:
        """Lift the weaver, travel to knot pair (2k, 2k+1), lower it (PPP arm, simulated)."""
        lift = self.lc.arm.lift
        t = self.move("arm", "lift", {"arm/z": lift}) if lift > 0 else 0.0
        t += self.move("arm", "travel", {"arm/x": self.geo.pair_x(k)}, trace=("arm/x",) if trace else ())
        if lift > 0:
            t += self.move("arm", "lower", {"arm/z": 0.0})
        return t

    def prepare_pile(self, color: int) -> tuple[dict[str, float], int]:
        """Select the tube of ``color``, index the handler, cut, unalign, present (Fig. 6.17).

        Returns the time per mechanism and the colour actually under the knife at the cut
        (from the simulated box position).
        """
        p = self.lc.pile
        if not 0 <= color < self.palette_size:
            raise ValueError(f"colour {color} has no tube; tubes 0..{self.palette_size - 1}")
        times = {"colour": 0.0, "geneva": 0.0, "knife": 0.0}
        step = 2 * math.pi
        times["colour"] += self.move("colour", "select tube", {"pile/box": color * p.tube_pitch})
        times["geneva"] += self.move("geneva", "index (draw pile)", {"pile/driver": self.ref[self._driver] + step})
        times["knife"] += self.move("knife", "cut", {"pile/knife": p.knife_stroke})
        cut_color = int(round(self.q("pile/box") / p.tube_pitch))
        aligned = abs(self.q("pile/box") - cut_color * p.tube_pitch) <= p.tolerance
        times["knife"] += self.move("knife", "open", {"pile/knife": 0.0})
        times["colour"] += self.move("colour", "unalign", {"pile/box": (color + 0.5) * p.tube_pitch})
        for _ in range(p.indexes_per_knot - 1):
            times["geneva"] += self.move(
                "geneva", "index (present pile)", {"pile/driver": self.ref[self._driver] + step}
            )
        return times, (cut_color if aligned else -1)

    def cut_pile(self, trace: bool = False) -> float:
        """The pile cutter crosses the patch (every ``cutter.every_rows`` rows)."""
        goal = -self.cutter_side * self.geo.cutter_park
        dur = self.move("cutter", "cut pile", {"cutter/blade": goal}, trace=("cutter/blade",) if trace else ())
        self.cutter_side = -self.cutter_side
        return dur

    def row_weaving(self) -> dict[str, float]:
        """Shed, weft, counter-shed, weft, beat-up, shed closed: the row before its knots."""
        out = {"heddle": 0.0, "weft": 0.0, "sley": 0.0}
        out["heddle"] += self.shed(+1, "open shed")
        out["weft"] += self.weft_pass("weft pass 1")
        out["heddle"] += self.shed(-1, "counter-shed")
        out["weft"] += self.weft_pass("weft pass 2")
        out["sley"] += self.beat_up()
        out["heddle"] += self.shed(0, "close shed")
        return out

    def render(
        self,
        width: int = 900,
        height: int = 600,
        azimuth: float = -65.0,
        elevation: float = -18.0,
        distance: float = 0.36,
        lookat=(0.0, 0.0, 0.08),
    ) -> np.ndarray:
        """An RGB picture of the mechanism model as it stands (needs ``MUJOCO_GL=egl`` when headless)."""
        cam = mujoco.MjvCamera()
        cam.lookat[:] = lookat
        cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
        with mujoco.Renderer(self.model, height, width) as r:
            r.update_scene(self.data, camera=cam)
            return r.render()
