"""The two hold tests a released knot is judged by: ``bare`` and ``woven``.

* ``bare``: the pull test alone (:func:`knotenv.knots.pulltest.pull_test`: −y, then +z).
* ``woven``: first the next weft is woven over the knot the way a carpet loom does it, then the same two pulls with
  the same ramp, creep, displacement and seat limits. The weft belongs to the carpet's structure, not the weaver:
  the weaver stays clear throughout, as in the bare test.

  1. **Shed opens**: every warp of the window swings about its point at the fell line, alternately to the front
     and to the back, to ``weft.shed_half_angle`` (:meth:`knotenv.sim.weft.WeftRig.shed`). The knot's open side,
     the warp its word crosses only once (the Persian knot's half turn), goes to the front, so the weft passes
     behind it, over the yarn that passes behind it.
  2. **Weft inserted**: the carrier draws the weft through the open shed at ``weft.insertion_height`` above the
     fell, left to right, at ``weft.carrier_speed``, under ``weft.tension``; then it lets go of the far end,
     which the weft's tension beyond the window keeps.
  3. **Shed closes**: every warp swings back into the sheet's plane; the weft, behind the front layer's warps and
     in front of the back layer's, now weaves between them.
  4. **Beat-up** on the closed shed: the sley's dents press the weft down onto the knot, each with the beat-up
     force of its stretch of weft (``weft.beat_force_per_width`` × pitch): a smooth stroke over ``weft.beat_time``
     to just above a seated knot, then on at ``weft.beat_speed`` until each dent stops on its weft.
  5. **Lock**: the changed shed's grip. Each warp holds the weft's joint that lies on it where it is
     (:meth:`knotenv.sim.weft.WeftRig.lock`); a shed that really changed would cross the warps over the weft
     1–2 mm above the fell, where the scene's 10–30 mm warp links cannot bend, so this is its equivalent
     constraint. The dents press ``weft.lock_time`` longer, then lift clear.
  6. The pulls.

The deepest overlap of the weft with the yarn over every frame of steps 2 to 5 is measured (``penetration`` in the
result, per step in ``depths``); the test fails if it exceeds the contact margin, the width of
``sim.contact.solimp`` over which the scene's contacts stiffen (0.1 mm): the weft never appears inside the yarn.
``locked_penetration`` counts the dents' lift too.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from knotenv.knots.catalog import HOLD_TESTS
from knotenv.knots.pulltest import PullResult, pull_test
from knotenv.knots.state import observe_knot
from knotenv.sim.simulator import Simulator
from knotenv.sim.weft import DENT_RADIUS, PARK_CLEAR, park_z, weft_length, window_width

LIFT_TIME = 0.1  # s: the dents lift clear of the weft before the pulls
OVERTRAVEL = 0.3e-3  # m: the dents' lowest target lies this far into a weft lying on the fell (the loom's overtravel)
SETTLE_TIME = 0.02  # s: the carrier waits, holding the weft's end, before it lets go


@dataclasses.dataclass(frozen=True)
class WeftPlacement:
    """How the weft came to lie over the knot: the deepest weft–yarn overlap (m) over insertion, closing, beat and
    lock (the test fails above the contact margin, ``sim.contact.solimp``'s width), the deepest one also counting
    the dents' lift (m), the weft's lowest centre height above the fell over the knot's pair (m), the front layer's
    warps, and the sim time used (s)."""

    penetration: float
    locked_penetration: float
    weft_height: float
    front: tuple[int, ...]
    duration: float
    reason: str | None = None
    depths: dict = dataclasses.field(default_factory=dict)  # the deepest overlap in each phase, m
    locked: tuple = ()  # the warps that hold the weft once the shed has changed (WeftRig.lock)


def open_side(word: tuple) -> int:
    """0 (left target warp) or 1 (right): the warp the knot's word crosses fewer times, the right one on a tie."""
    n_left = sum(1 for c in word if str(c).startswith("L"))
    n_right = sum(1 for c in word if str(c).startswith("R"))
    return 0 if n_left < n_right else 1


def shed_layers(sim: Simulator, front_target: int) -> np.ndarray:
    """−1 (front) or +1 (back) per warp: ``front_target`` (0 left, 1 right target warp) in front, alternating."""
    k0 = sim.target_warps[front_target]
    return np.array([-1.0 if (k - k0) % 2 == 0 else 1.0 for k in range(sim.n_warps)])


def shed_opening(sim: Simulator) -> float:
    """y travel of each warp's top pin for the open shed, m: ``weft.shed_half_angle`` over the warp above the fell."""
    c = sim.cfg
    return (c.warp.z_top - c.fell.z_top) * math.tan(math.radians(c.weft.shed_half_angle))


def place_weft(
    sim: Simulator, front_target: int, on_step: Callable[[Simulator], None] | None = None
) -> WeftPlacement | None:
    """Steps 1–4 of the woven test (module doc). None if the simulation went unstable."""
    rig = sim.weft
    if rig is None:
        raise ValueError("the woven hold test needs a scene built with its weft (Simulator(..., with_weft=True))")
    m, d, c = sim.model, sim.data, sim.cfg
    t0 = sim.time
    layer = shed_layers(sim, front_target)
    s_open = shed_opening(sim)
    yarn = sim.yarn_geoms
    width = window_width(c)
    # the far end from the window's left edge to where the weft's joints lie on the warps (x = ±pitch/2, ...) and
    # its links cross the gaps under the dents
    travel = 0.5 * (width + weft_length(c)) - 0.5 * c.warp.pitch
    z0 = park_z(c)
    dent_top = z0 + c.weft.radius + DENT_RADIUS + PARK_CLEAR
    # the lowest a dent goes: pressing a weft that lies on the fell (OVERTRAVEL into it), so no dent ever passes
    # below its weft; over the knot every dent stops higher, on its weft
    dent_low = c.fell.z_top + 2 * c.weft.radius + DENT_RADIUS - OVERTRAVEL
    dent_near = c.fell.z_top + c.task.seated_height + 2 * c.weft.radius + DENT_RADIUS  # over a seated knot's weft

    depths: dict[str, float] = {}

    def run(duration: float, update: Callable[[float], None], phase: str | None) -> bool:
        n = max(1, int(round(duration / sim.dt)))
        for i in range(n):
            update((i + 1) / n)
            if not sim.step():
                return False
            if phase is not None:
                depths[phase] = max(depths.get(phase, 0.0), rig.penetration(m, d, yarn))
            if on_step is not None:
                on_step(sim)
        return True

    rig.contacts(m, True)
    rig.tension(d, both=False)
    d.mocap_pos[rig.carrier] = (-0.5 * width, 0.0, z0)
    d.eq_active[rig.carry] = 1
    rig.dents_to(d, dent_top)
    wc = c.weft

    def shed(f):
        rig.shed(m, layer, s_open * f)

    def carry(f):  # a smooth start and stop: the weft is at rest when the carrier lets go
        d.mocap_pos[rig.carrier, 0] = -0.5 * width + f * f * (3.0 - 2.0 * f) * travel

    def approach(f):  # a smooth stroke down to just above a seated knot
        rig.dents_to(d, dent_top + f * f * (3.0 - 2.0 * f) * (dent_near - dent_top))

    def beat(f):  # then slowly, so the dents land on the knot nearly at rest
        rig.dents_to(d, dent_near + f * (dent_low - dent_near))

    def close(f):
        rig.shed(m, layer, s_open * (1.0 - f))

    ok = run(wc.shed_time, shed, None)
    ok = ok and run(1.5 * travel / wc.carrier_speed, carry, "insert")  # (the smooth profile's peak: 1.5 x the mean)
    ok = ok and run(SETTLE_TIME, lambda f: None, "insert")
    if ok:
        d.eq_active[rig.carry] = 0
        rig.tension(d, both=True)
    ok = ok and run(wc.shed_time, close, "close")
    ok = ok and run(wc.beat_time, approach, "beat")
    ok = ok and run((dent_near - dent_low) / wc.beat_speed, beat, "beat")
    held = rig.lock(m, d, sim.warp_points()[:, 0, 0]) if ok else []
    ok = ok and run(wc.lock_time, lambda f: None, "beat")
    beat_depth = max(depths.values(), default=0.0)
    ok = ok and run(LIFT_TIME, lambda f: rig.dents_to(d, dent_low + f * (dent_top - dent_low)), "lift")
    if not ok:
        return None
    pts = rig.points(d)
    tl, tr = sim.target_warps
    w = sim.warp_points()
    xl, xr = float(np.mean(w[tl][:, 0])), float(np.mean(w[tr][:, 0]))
    over = (pts[:, 0] > xl - c.warp.pitch / 2) & (pts[:, 0] < xr + c.warp.pitch / 2)
    height = float(pts[over, 2].min() - c.fell.z_top) if over.any() else float("nan")
    reason = None
    limit = c.sim.contact.solimp[2]
    if beat_depth > limit:
        reason = f"weft penetrated the yarn by {beat_depth * 1e3:.3f} mm (contact margin {limit * 1e3:.2f} mm)"
    front = tuple(int(k) for k in np.flatnonzero(layer < 0))
    return WeftPlacement(beat_depth, max(depths.values()), height, front, sim.time - t0, reason, depths, tuple(held))


def run_hold_test(
    name: str,
    sim: Simulator,
    *,
    force: float,
    duration: float,
    seat_tolerance: float,
    knot_radius: float,
    ramp: float,
    seated_height: float,
    max_creep: float,
    on_step: Callable[[Simulator], None] | None = None,
) -> tuple[PullResult, WeftPlacement | None]:
    """The hold test ``name`` (``bare`` or ``woven``) on the released knot in ``sim``; the woven test's weft
    placement too (None for ``bare``). The pull's limits are the same for both."""
    if name not in HOLD_TESTS:
        raise ValueError(f"hold test {name!r} is not known; choose one of {list(HOLD_TESTS)}")
    placement = None
    t0 = sim.time
    if name == "woven":
        tl, tr = sim.target_warps
        w = sim.warp_points()
        k = observe_knot(sim.yarn_points(), w[tl], w[tr], sim.cfg.fell.z_top, knot_radius)
        placement = place_weft(sim, open_side(k.word), on_step)
        if placement is None:
            return PullResult(False, k.knot_class, k.knot_class, 0.0, True, k, "unstable", (), sim.time - t0), None
        if placement.reason is not None:
            return PullResult(False, k.knot_class, k.knot_class, 0.0, False, k, placement.reason, (), 0.0), placement
    res = pull_test(
        sim,
        force,
        duration,
        seat_tolerance,
        knot_radius,
        ramp=ramp,
        seated_height=seated_height,
        max_creep=max_creep,
        on_step=on_step,
    )
    return dataclasses.replace(res, duration=sim.time - t0), placement


def hold_test_plan(choice: str, catalog_test: str) -> tuple[tuple[str, ...], str]:
    """The hold tests ``task.hold_test`` = ``choice`` runs, in order, and the one that decides success.

    ``"catalog"`` runs the knot's own (``catalog_test``); ``"bare"`` or ``"woven"`` that one, which then decides;
    ``"both"`` runs the other test first and the catalog's last (it decides, and the knot is left as it found it).
    """
    if choice == "catalog":
        return (catalog_test,), catalog_test
    if choice in HOLD_TESTS:
        return (choice,), choice
    if choice == "both":
        other = next(t for t in HOLD_TESTS if t != catalog_test)
        return (other, catalog_test), catalog_test
    raise ValueError(f"task.hold_test={choice!r} is not allowed; choose one of catalog, {', '.join(HOLD_TESTS)}, both")


def hold_summary(res: PullResult, placed: WeftPlacement | None) -> dict:
    """One hold test's result for ``info["hold_tests"]``: plain numbers (m, m/s, s)."""
    out = {
        "holds": bool(res.holds),
        "reason": res.reason,
        "class_after": res.class_after,
        "displacement": float(res.displacement),
        "creep": [float(c) for c in res.creep],
        "duration": float(res.duration),
    }
    if placed is not None:
        out["weft"] = {
            "penetration": float(placed.penetration),
            "locked_penetration": float(placed.locked_penetration),
            "height": float(placed.weft_height),
            "front_warps": list(placed.front),
        }
    return out
