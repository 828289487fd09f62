"""The next weft, its carrier and the sley's comb: the parts of the ``woven`` hold test (knotenv.knots.hold_tests).

Built (``weft/`` prefix) only into a scene whose env runs the woven test (``task.hold_test``), so the bare scene is
the same model as without it.

* **Weft**: a tensioned cotton weft, ``weft.segments`` capsule links of ``weft.radius`` on hinge pairs, 1.5 times
  as long as the window's fell (the loom's weft runs on beyond the window), with a contact shell of
  ``weft.contact_margin``. Its first link has a free joint (the bobbin's end,
  pulled with ``weft.tension`` along −x); its last is held by the carrier through a connect equality, and once the
  carrier lets go, by the same tension along +x (the weft beyond the window's right edge). Gravity-compensated,
  like the yarn. It waits parked left of the window, at ``weft.insertion_height`` above the fell, with its contacts
  off, until the test passes it through the shed.
* **Carrier**: a mocap body that draws the weft's far end through the open shed, left to right.
* **Sley comb**: one dent per warp gap of the window (and one beyond each outer warp), each a flat plate spanning
  the shed on its own vertical slide with a position servo whose force saturates at the beat-up force of its
  stretch of weft, ``weft.beat_force_per_width`` × the pitch. A row of knots shares a rigid comb's force evenly;
  the window has one knot, so independent dents give each stretch its share instead of loading the one knot with
  the window's whole force. The dents touch only the weft (they pass between the warps).
* **Lock**: a connect equality between each weft joint and each window warp (``lock{i}_{k}``), off until the test
  locks the beaten weft (:meth:`WeftRig.lock`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from knotenv.config import KnotEnvConfig
from knotenv.sim import warps
from knotenv.sim.common import (
    FELL,
    KNOT,
    RGBA,
    SLEY,
    WARP,
    WEFT,
    YARN,
    add_bending_hinges,
    add_capsule_link,
    collision,
)

PREFIX = "weft/"
PARK_CLEAR = 1e-3  # m: the dents wait this far above the parked weft
DENT_RADIUS = 0.6e-3  # m: half the height of a dent's pressing edge (thicker than the weft: it cannot pass it)
DENT_DEPTH = 4e-3  # m: half a dent's depth along y: it spans the shed, so the weft cannot roll out from under it
DENT_MASS = 2e-3  # kg: a dent with its share of the comb (a crutch: light, so it follows its servo)
DENT_KP_TRAVEL = 0.5e-3  # m: a dent's servo error at which its force saturates (sets its kp)
WEFT_RGBA = (0.3, 0.5, 0.85, 1.0)  # the next weft, drawn blue so it stands out from the cream warps
WEFT_AFFINITY = YARN | WARP | FELL | KNOT | SLEY  # the weft touches the pile, the warps, the fell and the dents


def window_width(cfg: KnotEnvConfig) -> float:
    """Width of the window's fell and weft, m (the fell's, :func:`knotenv.sim.scene.build_scene`)."""
    return (2 * cfg.warp.n_neighbours + 4) * cfg.warp.pitch


def weft_length(cfg: KnotEnvConfig) -> float:
    """Length of the weft chain, m: 1.5 window widths, so its ends lie beyond the outer warps however it bends."""
    return 1.5 * window_width(cfg)


def dent_x(cfg: KnotEnvConfig) -> np.ndarray:
    """x of each dent: the centre of every gap between the window's warps and one pitch beyond each outer warp."""
    k = cfg.warp.n_neighbours + 1
    return np.arange(-k, k + 1) * cfg.warp.pitch


def dent_force(cfg: KnotEnvConfig) -> float:
    """Force limit of one dent: the beat-up force on one pitch of weft, N."""
    return cfg.weft.beat_force_per_width * cfg.warp.pitch


def park_z(cfg: KnotEnvConfig) -> float:
    return cfg.fell.z_top + cfg.weft.insertion_height


def build_weft(cfg: KnotEnvConfig) -> mujoco.MjSpec:
    """The weft chain (``w{i}``, ``wg{i}``), the carrier (``carrier``, equality ``carry``) and the dents."""
    wc = cfg.weft
    spec = mujoco.MjSpec()
    width = window_width(cfg)
    n = wc.segments
    seg = weft_length(cfg) / n
    z = park_z(cfg)
    mass = wc.linear_density * seg * wc.mass_scale
    stiff = 1e-9 / seg  # bending stiffness of a cotton weft, EI ~ 1e-9 N·m² (about a tenth of the wool pile's)
    parent = spec.worldbody.add_body(name="w0", pos=[-0.5 * width - weft_length(cfg), 0.0, z], gravcomp=1.0)
    parent.add_freejoint(name="w0_free")
    for i in range(n):
        if i:
            parent = parent.add_body(name=f"w{i}", pos=[seg, 0, 0], gravcomp=1.0)
            add_bending_hinges(parent, f"w{i}", stiffness=stiff, damping=1e-6, armature=1e-9)
        g = add_capsule_link(
            parent, f"wg{i}", seg, wc.radius, mass=mass, rgba=WEFT_RGBA, condim=3, margin=wc.contact_margin
        )
        collision(g, WEFT, WEFT_AFFINITY)  # (contact parameters are set on colliding geoms; then :func:`park`)
    parent.add_site(name="end1", pos=[seg, 0, 0], size=[2e-4, 0, 0], group=3)
    carrier = spec.worldbody.add_body(name="carrier", pos=[-0.5 * width, 0.0, z], mocap=True)
    g = carrier.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.6e-3, 0, 0], rgba=RGBA["mech"], group=3)
    collision(g, 0, 0)
    eq = spec.add_equality(name="carry", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_BODY)
    eq.name1, eq.name2 = f"w{n - 1}", "carrier"
    eq.data[0:3] = [seg, 0, 0]
    eq.solref = [0.005, 1.0]
    f = dent_force(cfg)
    kp = f / DENT_KP_TRAVEL
    half = 0.5 * (cfg.warp.pitch - 2 * cfg.warp.radius) - 0.2e-3
    z_dent = z + wc.radius + DENT_RADIUS + PARK_CLEAR
    for j, x in enumerate(dent_x(cfg).tolist()):
        b = spec.worldbody.add_body(name=f"dent{j}", pos=[x, 0.0, z_dent], gravcomp=1.0)
        b.add_joint(name=f"dent{j}_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], damping=0.0, armature=0.0)
        g = b.add_geom(
            name=f"dent{j}_g",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half, DENT_DEPTH, DENT_RADIUS],
            mass=DENT_MASS,
            rgba=RGBA["mech"],
            group=3,  # (hidden in pictures: parked above the knot, the comb would hide it from the top camera)
        )
        collision(g, SLEY, 0)
        act = spec.add_actuator(name=f"dent{j}", target=f"dent{j}_z", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp, kv=2.0 * math.sqrt(kp * DENT_MASS))
        act.ctrllimited = True
        act.ctrlrange = [-0.05, 0.05]
        act.forcelimited = True
        act.forcerange = [-f, f]
    return spec


def lock_link(cfg: KnotEnvConfig, k: int) -> int:
    """The link of warp ``k`` that the beaten weft lies against: the one holding the height of a seated knot's top."""
    n = warps.warp_segments(cfg.warp, k)
    z = cfg.fell.z_top + 0.5 * cfg.task.seated_height
    return min(n - 1, max(0, int((z - cfg.warp.z_bottom) / ((cfg.warp.z_top - cfg.warp.z_bottom) / n))))


def add_locks(spec: mujoco.MjSpec, cfg: KnotEnvConfig):
    """One connect equality per weft joint and window warp (``weft/lock{i}_{k}``), off until the weft is locked.

    The shed's change locks a beaten weft between the warps it crosses: each warp crosses over it and no longer
    lets it slide along. :meth:`WeftRig.lock` switches on, for each warp, the one joining it to the weft's joint
    that lies on it, holding the two where they are.
    """
    n_warps = 2 * cfg.warp.n_neighbours + 2
    for i in range(1, cfg.weft.segments):
        for k in range(n_warps):
            eq = spec.add_equality(name=f"{PREFIX}lock{i}_{k}", type=mujoco.mjtEq.mjEQ_CONNECT)
            eq.objtype = mujoco.mjtObj.mjOBJ_BODY
            eq.name1, eq.name2 = f"{PREFIX}w{i}", f"loom/w{k}_s{lock_link(cfg, k)}"
            eq.active = False
            eq.solref = [cfg.weaver.grip_solref, 1.0]


def park(spec: mujoco.MjSpec):
    """The weft's contacts off in the built scene (once its contact parameters are set): it waits out of the way."""
    for g in spec.geoms:
        if g.name.startswith(f"{PREFIX}wg"):
            collision(g, 0, 0)


class WeftRig:
    """Handles of the built weft, carrier, dents, warp pins and tensioners; the hold test moves them."""

    def __init__(self, model: mujoco.MjModel, cfg: KnotEnvConfig, n_warps: int, static: np.ndarray):
        if np.any(static):
            raise ValueError(
                "the woven hold test swings every warp of the shed: warp.neighbour_model must be 'chain', not 'static'"
            )
        m = model
        self.cfg = cfg
        nid = mujoco.mj_name2id
        n = cfg.weft.segments
        self.geoms = np.array([nid(m, mujoco.mjtObj.mjOBJ_GEOM, f"{PREFIX}wg{i}") for i in range(n)])
        self.bodies = m.geom_bodyid[self.geoms]
        self.ends = (int(self.bodies[0]), int(self.bodies[-1]))
        self.carrier = int(m.body_mocapid[nid(m, mujoco.mjtObj.mjOBJ_BODY, f"{PREFIX}carrier")])
        self.carry = nid(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{PREFIX}carry")
        n_dents = len(dent_x(cfg))
        self.dent_act = np.array([nid(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{PREFIX}dent{j}") for j in range(n_dents)])
        self.dent_qpos = m.jnt_qposadr[m.actuator_trnid[self.dent_act, 0]]
        self.dent_z0 = park_z(cfg) + cfg.weft.radius + DENT_RADIUS + PARK_CLEAR
        self.pins = [nid(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"loom/w{k}_pin") for k in range(n_warps)]
        self.tensioners = [nid(m, mujoco.mjtObj.mjOBJ_BODY, f"loom/w{k}_tensioner") for k in range(n_warps)]
        self.dofs = np.array(
            [d for b in self.bodies.tolist() for d in range(m.body_dofadr[b], m.body_dofadr[b] + m.body_dofnum[b])]
        )
        self._pin_y0 = m.eq_data[self.pins, 4].copy()
        self.locks = np.array(
            [
                [nid(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{PREFIX}lock{i}_{k}") for k in range(n_warps)]
                for i in range(1, n)
            ]
        )  # (joints, warps)
        self.lock_bodies = [nid(m, mujoco.mjtObj.mjOBJ_BODY, f"loom/w{k}_s{lock_link(cfg, k)}") for k in range(n_warps)]
        self._base_y0 = m.body_pos[self.tensioners, 1].copy()

    def contacts(self, model: mujoco.MjModel, on: bool):
        """The weft's contacts on or off (its geoms' bits and its bodies', which MuJoCo's broad phase reads)."""
        for arr, bits in ((model.geom_contype, WEFT), (model.geom_conaffinity, WEFT_AFFINITY)):
            arr[self.geoms] = bits if on else 0
        for arr, bits in ((model.body_contype, WEFT), (model.body_conaffinity, WEFT_AFFINITY)):
            arr[self.bodies] = bits if on else 0

    def shed(self, model: mujoco.MjModel, layer: np.ndarray, opening: float):
        """Swing every warp about the fell line: warp k's top pin to ``layer[k] * opening`` in y and its lower end
        (inside the fell) the opposite way in proportion, so the warp crosses the fell line where it was.

        The heddle's motion seen from the window: the loom's heddle moves each warp at the heddle, and the woven
        carpet below holds it at the fell, so each warp turns about its point at the fell.
        """
        c = self.cfg
        up = c.warp.z_top - c.fell.z_top
        down = c.fell.z_top - c.warp.z_bottom
        dy = np.asarray(layer, float) * opening
        model.eq_data[self.pins, 4] = self._pin_y0 + dy
        model.body_pos[self.tensioners, 1] = self._base_y0 - dy * down / up

    def lock(self, model: mujoco.MjModel, data: mujoco.MjData, warp_x: np.ndarray) -> list[int]:
        """The changed shed's grip: each warp holds the weft joint that lies on it (within half a pitch in x) where
        it is now. Returns the warps that hold a joint."""
        joints = data.xpos[self.bodies[1:]]  # each link's body origin is its joint with the link before
        held = []
        for k, x in enumerate(np.asarray(warp_x).tolist()):
            i = int(np.argmin(np.abs(joints[:, 0] - x)))
            if abs(joints[i, 0] - x) > 0.5 * self.cfg.warp.pitch:
                continue
            eq, b = int(self.locks[i, k]), self.lock_bodies[k]
            p = joints[i]
            model.eq_data[eq, 0:3] = 0.0
            model.eq_data[eq, 3:6] = data.xmat[b].reshape(3, 3).T @ (p - data.xpos[b])
            data.eq_active[eq] = 1
            held.append(k)
        return held

    def unlock(self, data: mujoco.MjData):
        data.eq_active[self.locks.ravel()] = 0

    def remove(self, model: mujoco.MjModel, data: mujoco.MjData):
        """Take the weft out of the scene where it lies: contacts and tension off, the weft at rest (tests)."""
        self.contacts(model, False)
        self.release(data)
        self.unlock(data)
        data.qvel[self.dofs] = 0.0

    def restore(self, model: mujoco.MjModel):
        """The warps back in the plane of the sheet (the pins and tensioners as built), the weft's contacts off."""
        model.eq_data[self.pins, 4] = self._pin_y0
        model.body_pos[self.tensioners, 1] = self._base_y0
        self.contacts(model, False)

    def dents_to(self, data: mujoco.MjData, z: float):
        """Servo targets of every dent: their bars' centres at height ``z`` (each stops where its weft stops it)."""
        data.ctrl[self.dent_act] = z - self.dent_z0

    def dent_heights(self, data: mujoco.MjData) -> np.ndarray:
        return self.dent_z0 + data.qpos[self.dent_qpos]

    def tension(self, data: mujoco.MjData, both: bool):
        """The weft's tension on its ends: −x on the bobbin end always, +x on the far end once the carrier let go."""
        t = self.cfg.weft.tension
        data.xfrc_applied[self.ends[0], :3] = (-t, 0.0, 0.0)
        data.xfrc_applied[self.ends[1], :3] = (t, 0.0, 0.0) if both else (0.0, 0.0, 0.0)

    def release(self, data: mujoco.MjData):
        data.xfrc_applied[list(self.ends), :3] = 0.0

    def points(self, data: mujoco.MjData) -> np.ndarray:
        """(segments, 3) centres of the weft links, m."""
        return data.geom_xpos[self.geoms].copy()

    def penetration(self, model: mujoco.MjModel, data: mujoco.MjData, others: np.ndarray) -> float:
        """Deepest overlap of any weft link with any of ``others`` (geom ids), m (0 when none touch)."""
        worst = 0.0
        ft = np.zeros(6)
        for g in self.geoms.tolist():
            for o in others.tolist():
                d = mujoco.mj_geomDistance(model, data, g, int(o), 1e-3, ft)
                worst = max(worst, -d)
        return worst
