"""Pull test: does a released knot hold on its own?

The test measures only the knot: the env starts it once every grasp and handler
constraint is off and no weaver geom touches the yarn or comes within
:data:`CLEARANCE` of it (:func:`weaver_clearance`). It then pulls both tails
twice with ``force`` per tail, each pull ramped up over ``ramp`` (a step force
would throw the heavy crutch yarn, audit: 1045 m/s² on an end segment):

1. towards the pile side (−y), which tightens a Ghiordes knot onto its warps;
2. up along the warps (+z, away from the fell), which finds a knot that is only
   trapped, not locked.

The knot holds only if, after both pulls, its class is unchanged, its centre
has moved less than ``seat_tolerance`` from where it started, it is still
seated (``height < seated_height``), and at the end of each pull it creeps
slower than ``max_creep`` (measured over the last ``creep_window``). The creep
limit is what makes a finite pull meaningful: soft-friction creep of a few
mm/s would carry any knot past 2 mm given enough time, and a knot still
sliding when the pull ends has not been shown to hold. The actuators stay at
their last targets throughout, and the noslip passes run (``sim.noslip_phase``
may have left them off while the weaver held the yarn).
``on_step`` (optional) is called with the simulator after every ``frame_skip``
physics steps of the pull (while it is stable), e.g. to record the pull; it must
only read the simulation. Without it, the fully ramped pull is stepped in blocks
of up to :data:`COAST_FRAMES` frames (the same physics).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from knotenv.knots.state import KnotState, observe_knot
from knotenv.sim.simulator import Simulator

CLEARANCE = 1e-3  # m: no weaver geom may be closer than this to the yarn during the pull
# Once a pull's force is fully ramped and nothing reads the pull frame by frame (no ``on_step``), frames whose
# grasp logic can change nothing (:meth:`Simulator.grasps_idle`) are stepped in blocks of up to this many: the
# same physics to the bit, with the stability check (``Simulator.step``) after each block instead of each frame.
# It saves the per-frame Python (issue #12's env overhead); a block ends where the creep window starts.
COAST_FRAMES = 10
DIRECTIONS = (("-y", (0.0, -1.0, 0.0)), ("+z", (0.0, 0.0, 1.0)))


@dataclass(frozen=True)
class PullResult:
    holds: bool
    class_before: str
    class_after: str
    displacement: float  # m, knot centre after both pulls vs before
    unstable: bool
    after: KnotState
    reason: str | None = None  # why it did not hold
    creep: tuple = ()  # m/s at the end of each pull
    duration: float = 0.0  # s of sim time the test took


def weaver_clearance(sim: Simulator, distmax: float = 5e-3) -> float:
    """Smallest surface distance between any colliding weaver geom and any yarn geom (m, < 0 = contact)."""
    m, d = sim.model, sim.data
    best = distmax
    fromto = np.zeros(6)
    for g in sim.weaver_contact_geoms:
        for y in sim.yarn_geoms:
            best = min(best, mujoco.mj_geomDistance(m, d, int(g), int(y), distmax, fromto))
    return float(best)


def pull_test(
    sim: Simulator,
    force: float,
    duration: float,
    seat_tolerance: float,
    knot_radius: float,
    *,
    ramp: float = 0.05,
    seated_height: float = 4e-3,
    max_creep: float = 2e-3,
    creep_window: float = 0.1,
    on_step: Callable[[Simulator], None] | None = None,
) -> PullResult:
    """Pull −y then +z (``duration`` each, after a ``ramp``) and judge the knot; see the module doc."""
    cfg = sim.cfg
    tl, tr = sim.target_warps
    fell = cfg.fell.z_top

    def state():
        w = sim.warp_points()
        return observe_knot(sim.yarn_points(), w[tl], w[tr], fell, knot_radius)

    sim.noslip(True)  # exact Coulomb friction while the knot is judged, whatever sim.noslip_phase
    t0 = sim.time
    before = state()
    if before.knot_class == "none":
        return PullResult(False, "none", "none", 0.0, False, before, "no knot before the pull", (), 0.0)
    ends = [sim.model.site_bodyid[sim.model.site(f"yarn/end{k}").id] for k in (0, 1)]
    xf = sim.data.xfrc_applied
    h = sim.timestep
    n_ramp = max(1, int(round(ramp / h)))
    n_hold = max(1, int(round(duration / h)))
    n_win = max(1, min(n_hold, int(round(creep_window / h))))
    ok = True
    creep = []
    reason = None
    prev = np.zeros(3)
    for name, direction in DIRECTIONS:
        u = np.asarray(direction)
        total = n_ramp + n_hold
        done = 0
        c_win = None
        while done < total and ok:
            k = min(sim.frame_skip, total - done)
            s = min(1.0, (done + k) / n_ramp)  # ramp held per frame: from the previous pull's force to this one
            f = force * ((1.0 - s) * prev + s * u)
            for b in ends:
                xf[b, :3] = f
            if c_win is None and done + k > total - n_win:
                c_win = (sim.time, state().center)
            if s == 1.0 and on_step is None and sim.grasps_idle():
                while k < COAST_FRAMES * sim.frame_skip:  # the frames after it, while each would do the same
                    nxt = min(sim.frame_skip, total - done - k)
                    if nxt <= 0 or (c_win is None and done + k + nxt > total - n_win):
                        break
                    k += nxt
            ok = sim.step(k)
            done += k
            if on_step is not None and ok:
                on_step(sim)
        prev = u
        if not ok:
            break
        st = state()
        if c_win is not None and sim.time > c_win[0]:
            creep.append(float(np.linalg.norm(st.center - c_win[1]) / (sim.time - c_win[0])))
        if st.knot_class != before.knot_class and reason is None:
            reason = f"class changed to {st.knot_class!r} in the {name} pull"
    for b in ends:
        xf[b, :3] = 0.0
    after = st if ok else before  # (the last pull's own end state: nothing stepped since)
    disp = float(np.linalg.norm(after.center - before.center))
    if not ok:
        reason = "unstable"
    elif before.knot_class == "none":
        reason = "no knot before the pull"
    elif reason is None and after.knot_class != before.knot_class:
        reason = f"class changed to {after.knot_class!r}"
    elif reason is None and disp >= seat_tolerance:
        reason = f"knot moved {disp * 1e3:.2f} mm (limit {seat_tolerance * 1e3:.2f})"
    elif reason is None and after.height >= seated_height:
        reason = f"knot no longer seated ({after.height * 1e3:.2f} mm above the fell)"
    elif reason is None and creep and max(creep) >= max_creep:
        reason = f"knot still creeping at {max(creep) * 1e3:.2f} mm/s (limit {max_creep * 1e3:.2f})"
    holds = reason is None
    return PullResult(
        bool(holds),
        before.knot_class,
        after.knot_class,
        disp,
        not ok,
        after,
        reason,
        tuple(creep),
        max(0.0, sim.time - t0),
    )
