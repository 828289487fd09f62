"""The weaver's grasps on the yarn: when a gripper's grasp equality closes and opens, and the pile handler's
hand-over (a mixin of :class:`knotenv.sim.simulator.Simulator`, which owns the model, data and the ids used here)."""

from __future__ import annotations

import math

import numpy as np

# Grasp equality -> (gripper site, gripper jaw joint, yarn end site)
GRASP_SITES = {
    "grasp_l": ("weaver/finger_l_grip", "weaver/finger_l_jaw", "yarn/end0"),
    "grasp_r": ("weaver/finger_r_grip", "weaver/finger_l_jaw", "yarn/end1"),
    "pile_0": ("weaver/pile_grip", "weaver/pile_jaw", "yarn/end0"),
    "pile_1": ("weaver/pile_grip", "weaver/pile_jaw", "yarn/end1"),
}

# A grasp closes when its jaw is closed past this fraction of weaver.jaw_travel near the yarn end, and opens again past
# the second (update_grasps; grasps_idle asks whether the first can happen)
_JAW_CLOSES, _JAW_OPENS = 0.3, 0.5


class GraspLogic:
    """Grasp and handler switching; reads ``model``, ``data``, ``cfg`` and the grasp ids set by the simulator."""

    def update_grasps(self):
        """Close a grasp when its jaw closes near the yarn end; open it when the jaw opens.

        Every jaw and every grasp and handler flag is read once (Python numbers: cheap compares), and ``on``
        follows this call's own changes.
        """
        m, d = self.model, self.data
        cap = self.cfg.weaver.grip_capture
        qpos, ga = self._views.qpos, self._views.eq_active
        jaws, on = qpos[self._grasp_jaw].tolist(), ga[self._flag_eqs].tolist()
        for i, ((eq_id, site, _, end), jaw) in enumerate(zip(self._grasp_list, jaws, strict=True)):
            if on[i]:
                if jaw > _JAW_OPENS * self.jaw_open:
                    ga[eq_id] = on[i] = 0
                continue
            if jaw < _JAW_CLOSES * self.jaw_open and self._in_jaw(eq_id, d.site_xpos[site] - d.site_xpos[end], cap):
                gb = m.site_bodyid[site]
                m.eq_data[eq_id, 0:3] = m.site_pos[end]
                p = d.site_xpos[end]
                m.eq_data[eq_id, 3:6] = d.xmat[gb].reshape(3, 3).T @ (p - d.xpos[gb])
                ga[eq_id] = on[i] = 1
        grasp_l, grasp_r, pile_0, pile_1, *handlers = on
        if any(handlers):
            self._release_overloaded_handlers()
            h0, h1, hmid = self._handler_eqs
            # Hand-over: the pile handler lets go of an end once a knotting gripper holds it.
            if grasp_l:
                ga[h0] = 0
            if grasp_r:
                ga[h1] = 0
            # It keeps the middle (the future collar) in place until the pile-end gripper holds both tails.
            if pile_0 and pile_1:
                ga[hmid] = 0

    def _release_overloaded_handlers(self):
        """A handler clamp pulled harder than ``weaver.handler_hold`` lets its yarn point go (a finite clamp).

        Read from the constraint forces of the last physics step, once per env step.
        """
        hold = self.cfg.weaver.handler_hold
        if hold <= 0.0 or self.data.nefc == 0:
            return
        ga = self._views.eq_active
        force = self._handler_forces() if self._eq_rows is not None else self.equality_forces()[self._handler_eqs]
        for eq, f in zip(self._handler_eqs, force, strict=True):
            if ga[eq] and f > hold:
                ga[eq] = 0

    def _handler_forces(self) -> list[float]:
        """The handlers' :meth:`equality_forces` (the same numbers), read from the row layout instead of searched.

        MuJoCo lays out the equality rows first, in equality order, each active equality with its fixed row count
        (``_equality_rows`` in :mod:`knotenv.sim.simulator`), so an equality's rows start after those of the active
        ones before it. Once per env step while a handler holds the yarn (the search builds three arrays; this reads
        a few numbers).
        """
        on = self._views.eq_active.tolist()
        rows, f = self._eq_rows, self.data.efc_force
        start = [0]
        for k in range(len(rows) - 1):
            start.append(start[-1] + rows[k] * on[k])
        out = []
        for eq in self._handler_eqs:
            if not on[eq]:
                out.append(0.0)
                continue
            a = start[eq]
            out.append(math.sqrt(sum(x * x for x in f[a : a + rows[eq]].tolist())))
        return out

    def grasps_idle(self) -> bool:
        """No grasp or handler on and every jaw open past where a grasp could close: :meth:`update_grasps` then
        changes nothing for as long as the jaws stay open (the pull test steps such frames in blocks)."""
        if any(self.eq_flags()):
            return False
        return min(self._views.qpos[self._grasp_jaw].tolist()) >= _JAW_CLOSES * self.jaw_open

    def eq_flags(self) -> list[int]:
        """Active flags, one read: the grasps in ``GRASPS`` order, then the pile handlers 0, 1 and mid."""
        return self._views.eq_active[self._flag_eqs].tolist()

    def _in_jaw(self, eq_id: int, delta: np.ndarray, cap: float) -> bool:
        """Finger grippers catch within a sphere; the wide pile-end jaws within a box (±half width in x)."""
        if eq_id in self._pile_eqs:
            w = self.cfg.weaver
            return (
                abs(delta[0]) < w.pile_jaw_half_width and abs(delta[1]) < cap and abs(delta[2]) < w.pile_jaw_half_height
            )
        return float(np.linalg.norm(delta)) < cap

    def grasp_active(self, flags: list[int] | None = None) -> dict[str, bool]:
        """Each grasp on or off; from ``flags`` (an :meth:`eq_flags`) if given."""
        flags = self.eq_flags() if flags is None else flags
        return dict(zip(self.grasps, map(bool, flags[: len(self.grasps)]), strict=True))

    def held(self, flags: list[int] | None = None) -> bool:
        """Any grasp or pile-handler constraint on; from ``flags`` (an :meth:`eq_flags`) if given."""
        return any(self.eq_flags() if flags is None else flags)
