"""Pile preparation (thesis §6.2.4, Fig. 6.17): the tube selection box, the Geneva-indexed pile handler, the knife.

A mixin of :class:`knotenv.loom.mechanisms.LoomMechanisms`: it drives the servos of
:class:`knotenv.loom.servos.LoomServos` and draws its faults (``faults.geneva_slip``, ``faults.knife_fail``)
from the mechanisms' generator.
"""

from __future__ import annotations

import math

from knotenv.loom.drives import KnifeFault


class PilePreparation:
    """Select a colour's tube, index the pile handler, cut the pile and present it to the weaver."""

    def wheel_slot(self) -> tuple[int, bool]:
        """The handler's slot from the *simulated* wheel angle, and whether it rests at a station."""
        step = 2 * math.pi / self.lc.pile.handlings
        w = self.q("pile/wheel")
        k = int(round(w / step))
        return k, abs(w - k * step) <= self.lc.pile.angle_tolerance

    def handling_at(self, station: int) -> int | None:
        """The handling at ``station`` (0 = tube, 1 = knife, ``indexes_per_knot`` = weaver); None between stations."""
        k, at = self.wheel_slot()
        return (station - k) % self.lc.pile.handlings if at else None

    def geneva_index(self, phase: str) -> float:
        """One driver turn; with probability ``faults.geneva_slip`` the wheel slips one slot further (undetected)."""
        slip = self._draw(self.lc.faults.geneva_slip)
        if slip:
            self.fault_counts["geneva_slip"] += 1
            self._slip_from = float(self.ref[self._driver])
        try:
            return self.move("geneva", phase, {"pile/driver": self.ref[self._driver] + 2 * math.pi})
        finally:
            if slip:
                self.wheel_offset += 2 * math.pi / self.lc.pile.handlings
                self._slip_from = None

    def cut(self, drawn_by: int | None) -> float:
        """Close the knife on the tube mouth; a jam (``faults.knife_fail``) is seen at the closed-stop sensor.

        A jammed blade stops on its jam (``faults.knife_jam_depth`` of the stroke, a hard stop); the
        controller sees no closed-stop signal after ``faults.knife_detect_time``, opens the knife and cuts
        again; after ``faults.knife_retries`` failed retries the loom halts (:class:`KnifeFault`).

        ``drawn_by`` is the handling that gripped the yarn end at the tube station when the draw index
        began. The successful cut leaves it holding a pile of the tube in line at the cut (simulated box
        position), if the simulated wheel stopped with that handling past the knife (at a station other
        than the tube's); between tubes, or with the wheel off a station, it holds none.
        """
        p, f = self.lc.pile, self.lc.faults
        t, tries = 0.0, 0
        while True:
            jam = self._draw(f.knife_fail)
            if jam:
                self.fault_counts["knife_fail"] += 1
                self.model.jnt_range[self.knife_jnt, 1] = f.knife_jam_depth * p.knife_stroke
            phase = "cut" if tries == 0 else f"cut (retry {tries})"
            try:
                t += self.move(
                    "knife", phase, {"pile/knife": p.knife_stroke}, timeout=f.knife_detect_time, on_timeout="return"
                )
            finally:
                self.model.jnt_range[self.knife_jnt, 1] = p.knife_stroke
            if self.reached:
                break
            t += self.move("knife", "open after a failed cut", {"pile/knife": 0.0})
            tries += 1
            if tries > f.knife_retries:
                raise KnifeFault(
                    f"knife: the cut failed {tries} times (faults.knife_retries={f.knife_retries}); the loom halted"
                )
        box = self.q("pile/box")
        tube = int(round(box / p.tube_pitch))
        aligned = 0 <= tube < self.palette_size and abs(box - tube * p.tube_pitch) <= p.box.tolerance
        k, at = self.wheel_slot()
        n = self.lc.pile.handlings
        past_knife = drawn_by is not None and at and (drawn_by + k) % n != 0
        if drawn_by is not None:
            self.handler[drawn_by] = tube if (aligned and past_knife) else -1
        self.last_pile.update(cut_tube=tube if aligned else -1, cut_handling=drawn_by, knife_retries=tries)
        return t

    def prepare_pile(self, color: int) -> tuple[dict[str, float], int]:
        """Select the tube of ``color``, index the handler, cut, unalign, present (Fig. 6.17).

        Returns the time per mechanism and the colour of the pile in the handling that stopped in front
        of the weaver (from the simulated wheel angle; the pile got its colour from the simulated box
        position at the cut): -1 when that handling is empty (after a Geneva slip) or the wheel is off
        a station. ``self.last_pile`` holds the details.
        """
        p = self.lc.pile
        if not 0 <= color < self.palette_size:
            raise ValueError(f"colour {color} has no tube; tubes 0..{self.palette_size - 1}")
        self.last_pile = {"target": color}
        slips0 = self.fault_counts["geneva_slip"]
        times = {"colour": 0.0, "geneva": 0.0, "knife": 0.0}
        times["colour"] += self.move("colour", "select tube", {"pile/box": color * p.tube_pitch})
        drawn_by = self.handling_at(0)  # grips the yarn end of the tube in line
        times["geneva"] += self.geneva_index("index (draw pile)")
        times["knife"] += self.cut(drawn_by)
        times["knife"] += self.move("knife", "open", {"pile/knife": 0.0})
        times["colour"] += self.move("colour", "unalign", {"pile/box": (color + 0.5) * p.tube_pitch})
        for _ in range(p.indexes_per_knot - 1):
            times["geneva"] += self.geneva_index("index (present pile)")
        h = self.handling_at(p.indexes_per_knot % p.handlings)
        presented = -1 if h is None else self.handler[h]
        if h is not None:
            self.handler[h] = -1  # the weaver's grippers take it
        self.last_pile.update(
            presented_handling=h, presented=presented, geneva_slips=self.fault_counts["geneva_slip"] - slips0
        )
        return times, presented


__all__ = ["PilePreparation"]
