"""The knot env's knot checks, as a mixin of :class:`knotenv.envs.knot.KnotEnv`: the knot state and its gap,
the failure and pull-readiness checks, moving the weaver clear and the pull test, and the step's info.

They read the env's step snapshot (``_snap``), its simulator, config and episode bookkeeping (``_knot``,
``_released_since``, ``_loose_since``, ``_first_grasp``, ``_pull``, ...); ``KnotEnv`` owns those.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from knotenv.envs.weaver_clear import move_weaver_clear
from knotenv.knots import stages
from knotenv.knots.hold_tests import hold_summary, run_hold_test
from knotenv.knots.pulltest import CLEARANCE, PullResult, weaver_clearance
from knotenv.knots.state import KnotState, knot_gap, knot_wraps, observe_knot, with_wraps

SETTLE_TIME = 0.06  # s the released, seated knot must stay so before the pull test
KNOT_RADIUS = 2.5e-3  # m: yarn within this xy distance of a target warp belongs to the knot
DROP_DISTANCE = 0.03  # m: a yarn point this far from the knot site means the yarn is lost
LOOSE_TIME = 0.3  # s a yarn may lie released and unknotted before the episode fails


class KnotChecks:
    """The knot state, the checks that end an episode, the pull test and the info (see the module doc)."""

    def _observe_knot(self) -> KnotState:
        w = self._snap["warps"]
        tl, tr = self.sim.target_warps
        return observe_knot(self._snap["yarn"], w[tl], w[tr], self.cfg.fell.z_top, KNOT_RADIUS)

    def _refresh_knot(self, full: bool):
        """This step's knot state: observed whole if ``full`` or on every ``task.knot_check_every``-th step,
        else only its wraps (the observation's), the rest kept from the last whole observation.

        ``full`` whenever the yarn is free: the pull-readiness and release checks read the class and height, so
        the terminations and (through the wraps) the observation never wait for a check; only the reward's
        potential and the info's class, word, tails, height and gap may lag, by fewer than k steps.
        """
        self._since_check += 1
        if full or self._since_check >= self.cfg.task.knot_check_every:
            self._since_check = 0
            self._knot = self._observe_knot()
            self._gap = self._current_gap()
            return
        w = self._snap["warps"]
        tl, tr = self.sim.target_warps
        self._knot = with_wraps(self._knot, knot_wraps(self._snap["yarn"], w[tl], w[tr]))

    def _current_gap(self) -> float | None:
        """The knot's gap now, or None while the yarn has no knot class (no knot, no gap to judge)."""
        return None if self._knot.knot_class == "none" else float(self._knot_gap())

    def _info_gap(self) -> float | None:
        """``info["knot_gap"]``: the gap at the pull test's start once it ran; before, the gap at the last whole
        knot observation (:meth:`_refresh_knot`), or None while the yarn has no knot class."""
        if self._pull is not None:
            return float(self._gap_at_pull)
        return self._gap

    def _knot_gap(self) -> float:
        """Largest yarn–warp surface gap at the knot's crossings (NaN without a crossing), m."""
        w = self._snap["warps"]
        tl, tr = self.sim.target_warps
        c = self.cfg
        k = self._knot  # observed from the same snapshot, except after the pull test (its own last state)
        span = k.span if k is not None and self._pull is None else None
        return knot_gap(self._snap["yarn"], w[tl], w[tr], c.yarn.radius, c.warp.radius, span=span)

    def _check_failure(self) -> str | None:
        snap = self._snap
        d = snap["yarn"] - self.knot_site
        d *= d
        if np.maximum.reduce(np.add.reduce(d, axis=1)) > DROP_DISTANCE**2:  # (np.max, np.sum without their wrappers)
            return "yarn dropped"
        if snap["max_tension"] > self.cfg.warp.break_tension:
            return "warp tension over break limit"
        if self._first_grasp is not None and not snap["held"] and self._knot.knot_class == "none":
            if self._loose_since is None:
                self._loose_since = snap["time"]
            elif snap["time"] - self._loose_since >= LOOSE_TIME:
                return "released without a knot"
        else:
            self._loose_since = None
        return None

    def _ready_for_pull(self) -> bool:
        """Released (no grasp, no handler), knotted and seated for SETTLE_TIME."""
        if self._snap["held"] or self._first_grasp is None:
            self._released_since = None
            return False
        if self._knot.knot_class == "none" or self._knot.height >= self.cfg.task.seated_height:
            self._released_since = None
            return False
        if self._released_since is None:
            self._released_since = self._snap["time"]
        return self._snap["time"] - self._released_since >= SETTLE_TIME

    def _clear_and_pull(self) -> PullResult:
        """Move the weaver clear of the knot (lift the arm, retract the tools), let it settle, then pull.

        The pull test measures only the knot: it runs only if no grasp or handler is on and no weaver
        geom is within ``CLEARANCE`` of the yarn; otherwise the knot fails with that reason.
        """
        sim, task = self.sim, self.cfg.task
        t0 = sim.time
        self._pull_start = t0
        sim.noslip(True)  # from here on the released knot must not creep (sim.noslip_phase)
        ok = move_weaver_clear(sim, self.actuators, task)
        self._capture()
        if ok:
            self._knot = self._observe_knot()
        self._gap_at_pull = self._knot_gap() if ok else float("nan")
        reason = None
        if not ok:
            reason = "unstable"
        elif self._snap["held"]:
            reason = "a grasp or handler is still on"
        elif weaver_clearance(sim) < CLEARANCE:
            reason = f"weaver not clear of the yarn ({weaver_clearance(sim) * 1e3:.2f} mm < {CLEARANCE * 1e3:.1f} mm)"
        elif self._knot.knot_class == "none":
            reason = "no knot left once the weaver moved clear"
        if reason is not None:
            k = self._knot
            return PullResult(False, k.knot_class, k.knot_class, 0.0, not ok, k, reason, (), sim.time - t0)
        sim.neighbour_knot_contacts(False)  # the pull test judges the knot on its warps alone
        limits = dict(force=task.pull_force, duration=task.pull_duration, seat_tolerance=task.seat_tolerance)
        limits.update(ramp=task.pull_ramp, seated_height=task.seated_height, max_creep=task.pull_max_creep)
        start = sim.get_state() if len(self.hold_tests) > 1 else None
        for i, name in enumerate(self.hold_tests):  # the deciding test last: it leaves the knot as it ends
            if i:
                sim.set_state(start)
                sim.weft_restore()
            res, placed = run_hold_test(name, sim, knot_radius=KNOT_RADIUS, on_step=self.pull_hook, **limits)
            self._hold_results[name] = hold_summary(res, placed)
        return dataclasses.replace(res, duration=sim.time - t0)

    def _info(self, unstable: bool) -> dict:
        k = self._knot
        holds = None if self._pull is None else bool(self._pull.holds)
        knot_time = None
        if self._pull is not None and self._first_grasp is not None:
            knot_time = self._pull_start - self._first_grasp
        return {
            "knot_class": k.knot_class,
            "word": list(k.word),
            "wraps": tuple(map(float, k.wraps)),
            "tails_between": bool(k.tails_between),
            "knot_holds": holds,
            "knot_height": float(k.height),
            "knot_gap": self._info_gap(),
            "is_success": False,
            "unstable": bool(unstable),
            "sim_time": float(self.sim.time),
            "knot_time": knot_time,
            "pull_time": None if self._pull is None else float(self._pull.duration),
            "pull_reason": None if self._pull is None else self._pull.reason,
            "hold_test": self.hold_test,  # the test knot_holds reports (task.hold_test, else the catalog entry's)
            "hold_tests": dict(self._hold_results),  # each test that ran: holds, reason, displacement, creep, weft
            "warp_pitch": float(self.cfg.warp.pitch),
            "warp_tension": [self._snap["tensions"][k] for k in self.sim.target_warps] if not unstable else [],
            "stage": self._reached,  # how many ladder stages, from the first, the episode has reached so far
            "stage_name": stages.stage_label(self.knot, self._reached),  # the highest of them, or "none"
            "stages": dict(self._stages),  # each stage's predicate now (knotenv.knots.stages)
        }
