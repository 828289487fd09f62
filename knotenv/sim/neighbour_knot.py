"""The previous knot of the row, left on its warps as static yarn (issue #13).

On a loom the knots of a row sit side by side: knot ``k`` is tied on the warp pair two pitches to the
right of knot ``k - 1``, which is already tight on its own pair. The knot scene models that neighbour
as one capsule per yarn segment, fixed to the world, in the final shape of the previous knot
(``info["knot_shape"]`` of its episode), shifted two pitches to the left. It touches the new pile
yarn (wool on wool: ``yarn.friction``) and the finger tips, spreader jaws and comb, which must clear
it; it does not touch the warps it is wrapped around (they carry it in reality, and a static copy of a
shape that was wrapped around slightly different warps would otherwise be pressed into them).

Only the knot's body collides: its free tails (each end's run above ``task.seated_height``, which a
verified knot's collar and wraps lie below) are flexible wool that tools and yarn push aside, and as
rigid capsules they would be posts standing in the weaver's way (a first version with colliding tails
made the third knot of a row go unstable when the weaver moved clear through its neighbour's tails).
They are drawn, without contacts.

The capsules exist only with ``fell.neighbour_knot`` (the loom env turns it on). Without a shape at
reset they are switched off (no contact, not drawn), so the first knot of a row is tied alone.
"""

from __future__ import annotations

import mujoco
import numpy as np

from knotenv.sim.common import FINGER, KNOT, PUSHER, RGBA, SPREADER, YARN, collision

PREFIX = "carpet/"
CONTYPE, CONAFFINITY = KNOT, YARN | FINGER | SPREADER | PUSHER
PARKED = (0.0, 0.0, -1.0)  # where switched-off capsules wait, far below the scene


def build_neighbour_knot(lengths, radius: float) -> mujoco.MjSpec:
    """One capsule per pile segment (``lengths``: theirs, m), each on its own mocap body, parked and switched off
    until :func:`place`.

    Mocap bodies, not geoms moved inside one body: MuJoCo's broad and mid phase use bounding boxes that
    are computed at compile time in each body's frame, so a geom moved within its body would be culled
    where it was compiled. Moving a mocap body moves its box with it.
    """
    spec = mujoco.MjSpec()
    for i, length in enumerate(lengths):
        body = spec.worldbody.add_body(name=f"nk{i}", pos=list(PARKED), mocap=True)
        size = [radius, float(length) / 2, 0]
        g = body.add_geom(name=f"nk{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=size, rgba=RGBA["yarn"])
        collision(g, CONTYPE, CONAFFINITY)
    return spec


def geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """The neighbour knot's capsules in yarn order (empty without ``fell.neighbour_knot``)."""
    ids = []
    while (g := mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{PREFIX}nk{len(ids)}")) >= 0:
        ids.append(g)
    return np.array(ids, dtype=int)


def body_mask(points: np.ndarray, top: float) -> np.ndarray:
    """Which segments are the knot's body: all but each free tail's run above height ``top``.

    Walking in from each end, a segment belongs to the tail while its inner point is above ``top``.
    """
    z = np.asarray(points)[:, 2]
    n = len(z) - 1
    mask = np.ones(n, dtype=bool)
    i = 0
    while i < n and z[i + 1] > top:
        mask[i] = False
        i += 1
    j = n - 1
    while j >= 0 and z[j] > top:
        mask[j] = False
        j -= 1
    return mask


def beside(shape, pair_x: float, fell_z: float, tail_top: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """World points and collide mask for a knot ``shape`` (pair frame, z from the fell) on the pair whose
    middle is at ``pair_x`` (the pair to the left: -2 pitches on a regular sheet).

    ``None`` gives ``(None, None)`` (no neighbour); a malformed shape is passed on for :func:`place` to refuse.
    """
    if shape is None:
        return None, None
    rel = np.asarray(shape, dtype=float)
    points = rel + np.array([pair_x, 0.0, fell_z])
    ok = rel.ndim == 2 and rel.shape[1:] == (3,)
    return points, body_mask(rel, tail_top) if ok else None


def place(
    model: mujoco.MjModel, data: mujoco.MjData, points: np.ndarray | None, rgba=None, collide: np.ndarray | None = None
) -> None:
    """Lay the capsules along ``points`` ((n+1, 3) world metres, the yarn centre-line), or park them off.

    ``collide`` (one bool per segment, default all) says which capsules take part in contacts; the others
    are only drawn. Each capsule keeps the scene's segment length and is centred on its chord, so a shape
    whose chords differ from it (a knot of another yarn length) is drawn with slightly overlapping or
    gapped joints.
    """
    ids = geom_ids(model)
    if len(ids) == 0:
        raise ValueError("this scene has no neighbour knot; build it with fell.neighbour_knot=True")
    mocap = model.body_mocapid[model.geom_bodyid[ids]]
    if points is None:
        set_contacts(model, np.zeros(len(ids), dtype=bool))
        model.geom_rgba[ids, 3] = 0.0
        data.mocap_pos[mocap] = PARKED
        data.mocap_quat[mocap] = [1.0, 0.0, 0.0, 0.0]
        return
    p = np.asarray(points, dtype=float)
    if p.shape != (len(ids) + 1, 3) or not np.all(np.isfinite(p)):
        raise ValueError(f"a neighbour knot shape must be {len(ids) + 1} finite points of 3 coordinates, got {p.shape}")
    seg = p[1:] - p[:-1]
    length = np.linalg.norm(seg, axis=1)
    if np.any(length < 1e-6):
        raise ValueError("a neighbour knot shape has two coincident points")
    data.mocap_pos[mocap] = (p[1:] + p[:-1]) / 2
    for k, d in zip(mocap, seg / length[:, None], strict=True):
        mujoco.mju_quatZ2Vec(data.mocap_quat[k], d)
    mask = np.ones(len(ids), dtype=bool) if collide is None else np.asarray(collide, dtype=bool)
    if mask.shape != (len(ids),):
        raise ValueError(f"collide must give one bool per segment ({len(ids)}), got shape {mask.shape}")
    set_contacts(model, mask)
    model.geom_rgba[ids] = RGBA["yarn"] if rgba is None else rgba


def set_contacts(model: mujoco.MjModel, mask: np.ndarray) -> None:
    """Contacts on for the capsules where ``mask`` is true, off elsewhere (all off for the pull test)."""
    ids = geom_ids(model)
    mask = np.asarray(mask, dtype=bool)
    model.geom_contype[ids] = np.where(mask, CONTYPE, 0)
    model.geom_conaffinity[ids] = np.where(mask, CONAFFINITY, 0)


__all__ = ["PREFIX", "beside", "body_mask", "build_neighbour_knot", "geom_ids", "place", "set_contacts"]
