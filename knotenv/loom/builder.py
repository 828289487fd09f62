"""MjSpec builder of the loom mechanisms (the model half of :mod:`knotenv.loom.mechanisms`).

Geometry across the woven patch, the reduced warp model (tendons with the knot env's tension), heddle,
weft carrier, sley, PPP arm with pile preparation, and pile cutter. The simulator that runs their phases
is :class:`knotenv.loom.mechanisms.LoomMechanisms`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from knotenv.config.weft import WeftConfig
from knotenv.loom.config import LoomConfig
from knotenv.sim.common import RGBA

SLIDE, HINGE = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
BOX, CAP, CYL = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER
COMB_H = 0.02  # m: comb height below the swing pivot
PARK_CLEAR = 0.01  # m: the parked comb's lower edge clears the laid weft by this
ARM_Z0 = 0.02  # m: arm carriage height above the fell at working height (for show)
DRIVER_ARMATURE = 5e-6  # kg·m²: Geneva driver motor and gearbox inertia
STOP_TIMECONST = 1e-3  # s: end stops and joint limits (>= 2 timesteps)
GENEVA_CRANK = 0.006  # m: Geneva driver pin radius (the wheel radius follows from the slot count)


def vertical_load_per_warp(tension: float, working_angle_deg: float) -> float:
    """App. A: a warp held at the working angle on both legs pushes with 2·T·cos(angle) (15 N, 86° → 2.1 N)."""
    return 2.0 * tension * math.cos(math.radians(working_angle_deg))


def patch_x(n_warps: int, pitch: float) -> np.ndarray:
    """x of every warp of a regular patch, left to right, centred on the patch."""
    return (np.arange(n_warps) - (n_warps - 1) / 2) * pitch


BEAT_FORCE_PER_WIDTH = WeftConfig().beat_force_per_width  # N/m: the knot env's default (knotenv.config.weft)


class Geometry:
    """Where everything is across the patch: warp x, knot pair centres, park positions."""

    def __init__(self, lc: LoomConfig, knots: int, pitch: float, beat_force_per_width: float = BEAT_FORCE_PER_WIDTH):
        self.knots = knots
        self.pitch = pitch
        self.n_warps = 2 * knots + 2 * lc.loom.selvedge_warps
        # the sley press's force limit, N: the knot env's beat-up force per metre of weft (weft.beat_force_per_width,
        # the one field both envs read) over the patch's width
        self.beat_force = beat_force_per_width * self.n_warps * pitch
        self.warp_x = patch_x(self.n_warps, pitch)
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
    pin.add_geom(type=CYL, fromto=[-0.004, 0, 0, 0.004, 0, 0], size=[r, 0, 0], mass=0.05, rgba=RGBA["heddle"])
    span = g.half_width + 0.035
    platforms = {}
    for side, sy in (("front", -1), ("back", 1)):
        b = platforms[side] = w.add_body(name=f"heddle/{side}_b", pos=[0, 0, lf.heddle_z], gravcomp=1)
        _servo_joint(b, f"heddle/{side}", SLIDE, [0, 1, 0], damping=0.5)
        b.add_geom(
            type=BOX,
            pos=[0, sy * 0.006, sy * 0.004],
            size=[span, 0.002, 0.003],
            mass=h.drive.mass,
            rgba=RGBA["heddle"],
        )
        b.add_geom(
            type=BOX,
            pos=[-span + 0.005, sy * 0.006, sy * 0.004 + 0.004],
            size=[0.01, 0.002, 0.001],
            mass=1e-3,
            rgba=RGBA["mech"],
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
            rgba=RGBA["mech"],
            contype=0,
            conaffinity=0,
        )  # heddle wire (for show)
        t = spec.add_tendon(name=f"warp/w{j}", rgba=RGBA["warp"], width=4e-4)
        for s in ("fell", "eye", "beam"):
            t.wrap_site(f"warp/w{j}_{s}")
        a = spec.add_actuator(name=f"warp/w{j}_tension", target=f"warp/w{j}", trntype=mujoco.mjtTrn.mjTRN_TENDON)
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.gainprm[0] = 0.0
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        a.biasprm[0:3] = [-tension, 0.0, 0.0]  # constant pull: the warp tension
    _motor(spec, "heddle/pinion", h.torque)


def carrier_drag(lc: LoomConfig, load_per_warp: float) -> float:
    """Rolling resistance of the carrier's wheels on the warps under them, N."""
    return lc.weft.rolling_resistance * load_per_warp * lc.weft.footprint_warps


def weft_drag(lc: LoomConfig, load_per_warp: float, n_warps: int) -> float:
    """Friction of the beaten weft on every warp it crosses, N."""
    return lc.sley.weft_friction * load_per_warp * n_warps


def add_weft_carrier(spec, lc: LoomConfig, g: Geometry, load_per_warp: float):
    wc = lc.weft
    rr = carrier_drag(lc, load_per_warp)
    b = spec.worldbody.add_body(name="weft/carrier_b", pos=[0, 0, wc.insertion_z], gravcomp=1)
    lim = g.carrier_park + 0.05
    _servo_joint(b, "weft/carrier", SLIDE, [1, 0, 0], rng=(-lim, lim), damping=0.1, frictionloss=rr)
    b.add_geom(type=BOX, size=[0.012, 0.004, 0.003], mass=wc.drive.mass, rgba=RGBA["carrier"])
    b.add_geom(
        type=CYL, fromto=[0, 0, 0.003, 0, 0, 0.007], size=[0.002, 0, 0], mass=1e-3, rgba=RGBA["weft"]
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
            rgba=RGBA["wheel"],
            contype=0,
            conaffinity=0,
        )
    _motor(spec, "weft/carrier", wc.drive.force)


def add_sley(spec, lc: LoomConfig, g: Geometry, load_per_warp: float):
    s, wc = lc.sley, lc.weft
    w = spec.worldbody
    park = wc.insertion_z + s.weft_radius + PARK_CLEAR
    press = w.add_body(name="sley/press_b", pos=[0, 0, COMB_H], gravcomp=1)
    _servo_joint(press, "sley/press", SLIDE, [0, 0, 1], rng=(-0.01, park + 0.02), damping=0.5)
    press.add_geom(
        type=BOX, pos=[0, 0, 0.002], size=[g.half_width + 0.01, 0.003, 0.002], mass=s.drive.mass, rgba=RGBA["sley"]
    )
    comb = press.add_body(name="sley/comb_b", gravcomp=1)
    _servo_joint(comb, "sley/swing", HINGE, [1, 0, 0], rng=(-0.1, s.swing_angle + 0.2), damping=1e-3)
    cg = comb.add_geom(
        name="sley/comb",
        type=BOX,
        pos=[0, 0, -COMB_H / 2],
        size=[g.half_width + 0.005, 0.0006, COMB_H / 2],
        mass=0.2 * s.drive.mass,
        rgba=RGBA["sley"],
        solref=[0.002, 1.0],
        friction=[0.3, 0.005, 1e-4],
    )
    cg.contype, cg.conaffinity = 1, 0
    drag = weft_drag(lc, load_per_warp, g.n_warps)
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
        rgba=RGBA["weft"],
        solref=[0.002, 1.0],
    )
    wg.contype, wg.conaffinity = 0, 1
    w.add_geom(
        name="fell",
        type=BOX,
        pos=[0, 0, -0.005],
        size=[g.half_width + 0.01, 0.006, 0.005],
        mass=0,
        rgba=RGBA["fell"],
        contype=0,
        conaffinity=0,
    )
    _motor(spec, "sley/press", g.beat_force)
    _motor(spec, "sley/swing", g.beat_force * COMB_H)


def add_arm_and_pile_prep(spec, lc: LoomConfig, g: Geometry, palette_size: int):
    a, p = lc.arm, lc.pile
    bx = spec.worldbody.add_body(name="arm/x_b", pos=[0, -0.03, ARM_Z0], gravcomp=1)
    _servo_joint(bx, "arm/x", SLIDE, [1, 0, 0], damping=1.0)
    bx.add_geom(type=BOX, pos=[0, -0.01, 0.03], size=[0.006, 0.006, 0.006], mass=0.5 * a.drive.mass, rgba=RGBA["mech"])
    bz = bx.add_body(name="arm/z_b", gravcomp=1)
    _servo_joint(bz, "arm/z", SLIDE, [0, 0, 1], damping=1.0)
    bz.add_geom(type=BOX, pos=[0, 0.01, 0.0], size=[0.006, 0.01, 0.004], mass=0.5 * a.drive.mass, rgba=RGBA["mech"])
    # Pile preparation on the weaver (Fig. 6.17): tubes box, Geneva-indexed handler, knife.
    box = bz.add_body(name="pile/box_b", pos=[0, -0.005, 0.02], gravcomp=1)
    _servo_joint(box, "pile/box", SLIDE, [1, 0, 0], rng=(-p.tube_pitch, palette_size * p.tube_pitch), damping=0.2)
    for i in range(palette_size):
        x = -i * p.tube_pitch
        box.add_geom(
            type=CYL,
            fromto=[x, 0, 0, x, 0, 0.016],
            size=[0.003, 0, 0],
            mass=p.box.mass / palette_size,
            rgba=RGBA["pile"],
        )
    drv = bz.add_body(name="pile/driver_b", pos=[0.02, 0.0, 0.01], gravcomp=1)
    jd = _servo_joint(drv, "pile/driver", HINGE, [0, 1, 0], damping=1e-4)
    jd.armature = DRIVER_ARMATURE  # motor and gear inertia
    drv.add_geom(type=CYL, fromto=[0, -0.001, 0, 0, 0.001, 0], size=[GENEVA_CRANK, 0, 0], mass=0.005, rgba=RGBA["mech"])
    drv.add_geom(
        type=CYL,
        fromto=[GENEVA_CRANK, -0.003, 0, GENEVA_CRANK, 0.001, 0],
        size=[0.0006, 0, 0],
        mass=1e-4,
        rgba=RGBA["knife"],
    )  # drive pin
    whl = bz.add_body(
        name="pile/wheel_b", pos=[0.02 + GENEVA_CRANK / math.sin(math.pi / p.handlings), 0.0, 0.01], gravcomp=1
    )
    jw = _servo_joint(whl, "pile/wheel", HINGE, [0, 1, 0], damping=1e-5)
    jw.armature = p.wheel_inertia  # the handler with its piles
    r_w = GENEVA_CRANK / math.tan(math.pi / p.handlings)
    whl.add_geom(type=CYL, fromto=[0, -0.001, 0, 0, 0.001, 0], size=[r_w, 0, 0], mass=0.005, rgba=RGBA["pile"])
    for k in range(p.handlings):
        ang = 2 * math.pi * k / p.handlings
        whl.add_geom(
            type=BOX,
            pos=[0.8 * r_w * math.cos(ang), -0.0012, 0.8 * r_w * math.sin(ang)],
            size=[0.0008, 0.0002, 0.0008],
            mass=1e-5,
            rgba=RGBA["mech"],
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
    kn.add_geom(type=BOX, size=[0.006, 0.0003, 0.002], mass=p.knife_mass, rgba=RGBA["knife"])
    _motor(spec, "arm/x", a.drive.force)
    _motor(spec, "arm/z", a.drive.force)
    _motor(spec, "pile/box", p.box.force)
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
    b.add_geom(type=BOX, size=[0.004, 0.004, 0.0005], mass=c.drive.mass, rgba=RGBA["cutter"])
    _motor(spec, "cutter/blade", c.drive.force)


def build_loom(lc: LoomConfig, g: Geometry, tension: float, palette_size: int) -> mujoco.MjSpec:
    """The loom's MjSpec over the patch ``g``: warps pulled with ``tension`` (N), ``palette_size`` colour tubes."""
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
    add_pile_cutter(spec, lc, g, g.knots)
    spec.worldbody.add_camera(name="loom", pos=[0.05, -0.45, 0.25], xyaxes=[1, -0.1, 0, 0.05, 0.4, 0.9], fovy=40)
    return spec
