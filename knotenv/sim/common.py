"""Shared constants of the scene: collision bits, and the colours of the knot scene and the loom.

Contact happens when ``(contype_a & conaffinity_b) or (contype_b & conaffinity_a)``.
The bits below make exactly these pairs collide: yarn–yarn, yarn–warp,
yarn–fell, yarn–finger tip, yarn–pusher and spreader–warp, and, where the scene
has one, the neighbour knot with the yarn, finger tips, spreader and pusher.
Warps never touch the fell (they pass through the woven carpet), the neighbour
knot or each other, and the finger links pass the warp sheet without contact
(see docs/explanation/model.md).
"""

import mujoco

YARN = 1
WARP = 2
FELL = 4
FINGER = 8
SPREADER = 16
PUSHER = 32
KNOT = 64  # the previous knot of the row (knotenv/sim/neighbour_knot.py)
WEFT = 128  # the next weft of the woven hold test (knotenv/sim/weft.py)
SLEY = 256  # the sley comb's dents, which touch only the weft

YARN_AFFINITY = YARN | WARP | FELL | FINGER | PUSHER | KNOT

RGBA = {
    "warp": (0.93, 0.9, 0.82, 1.0),
    "target_warp": (0.98, 0.85, 0.6, 1.0),
    "yarn": (0.72, 0.12, 0.12, 1.0),
    "fell": (0.45, 0.35, 0.25, 1.0),
    "weft": (0.85, 0.8, 0.7, 1.0),
    "mech": (0.55, 0.6, 0.68, 1.0),
    "finger": (0.3, 0.45, 0.75, 1.0),
    "tip": (0.95, 0.75, 0.2, 1.0),
    "spreader": (0.25, 0.65, 0.35, 1.0),
    "pile": (0.6, 0.3, 0.7, 1.0),
    # the loom's mechanisms (knotenv.loom.builder)
    "heddle": (0.35, 0.5, 0.7, 1.0),
    "carrier": (0.8, 0.55, 0.2, 1.0),
    "wheel": (0.2, 0.2, 0.2, 1.0),
    "sley": (0.3, 0.6, 0.4, 1.0),
    "knife": (0.75, 0.75, 0.8, 1.0),
    "cutter": (0.7, 0.2, 0.2, 1.0),
}


AXES = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}


def add_capsule_link(body, name: str, length: float, radius: float, along: str = "x", **attrs):
    """One link of a cable (warp, yarn, weft): a capsule from ``body``'s origin ``length`` along its ``along`` axis."""
    end = [length * c for c in AXES[along]]
    return body.add_geom(
        name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *end], size=[radius, 0, 0], **attrs
    )


def add_bending_hinges(body, name: str, bend_axes: str = "yz", **attrs) -> None:
    """A cable joint that bends but does not twist: a hinge ``{name}_{a}`` about each of ``body``'s ``bend_axes``."""
    for ax in bend_axes:
        body.add_joint(name=f"{name}_{ax}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=AXES[ax], **attrs)


def add_position_actuator(
    spec: mujoco.MjSpec, name: str, joint: str, lo: float, hi: float, kp: float, kv: float, force: float | None = None
):
    """A position servo on ``joint`` with a control range equal to its travel."""
    act = spec.add_actuator()
    act.name = name
    act.target = joint
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.set_to_position(kp=kp, kv=kv)
    act.ctrllimited = True
    act.ctrlrange = [lo, hi]
    if force is not None:
        act.forcelimited = True
        act.forcerange = [-force, force]
    return act


def collision(geom, contype: int, conaffinity: int):
    geom.contype = contype
    geom.conaffinity = conaffinity
