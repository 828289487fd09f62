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

import mujoco
import numpy as np

from knotenv.loom.builder import PARK_CLEAR
from knotenv.loom.drives import KnifeFault, MechanismFault, PhaseRecord, Servo, Trapezoid, WeftBreak, geneva_angle
from knotenv.loom.pile import PilePreparation
from knotenv.loom.servos import LoomServos


# ------------------------------------------------------------------------------------------ simulator
class LoomMechanisms(PilePreparation, LoomServos):
    """Runs the mechanism phases; every duration is simulated time until the goal is reached."""

    def reset(self, rng: np.random.Generator | None = None):
        """Heddle neutral, carrier and cutter parked left, sley up and swung out, weft on the fell, arm at pair 0.

        Every handling of the pile handler is empty. ``rng`` draws the injected faults (``lc.faults``);
        without one, a generator seeded with 0.
        """
        m, d, g, lc = self.model, self.data, self.geo, self.lc
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.handler = [-1] * lc.pile.handlings  # colour of the pile each handling holds, -1 = empty
        self.wheel_offset = 0.0  # slots the wheel has slipped ahead of its driver, rad
        self._slip_from: float | None = None  # driver angle where a slipping index began
        self.fault_counts = {"geneva_slip": 0, "weft_break": 0, "knife_fail": 0}
        m.jnt_range[self.knife_jnt, 1] = lc.pile.knife_stroke
        self.set_fell(0.0)
        self.rows_woven = 0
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
        return self.fell_z + self.lc.weft.insertion_z + self.lc.sley.weft_radius + PARK_CLEAR

    # ---------------------------------------------------------------- phases (thesis work order, Fig. 6.26)
    def shed(self, sense: int, phase: str, trace: bool = False) -> float:
        """Heddle to ``sense`` = +1 (shed), -1 (counter-shed) or 0 (closed, warps in one plane)."""
        r, tol = self.lc.heddle.pinion_radius, self.lc.heddle.drive.tolerance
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
            self.data.qpos[self.weft_q] = self.fell_z + self.lc.weft.insertion_z
            self.data.qvel[self.weft_d] = 0.0
        goal = -self.carrier_side * self.geo.carrier_park
        if self._draw(self.lc.faults.weft_break):  # the weft parts somewhere in the shed; the stop motion halts
            self.fault_counts["weft_break"] += 1
            where = goal * float(self.rng.uniform(-1.0, 1.0))
            self.move("weft", f"{phase} (weft broke)", {"weft/carrier": where})
            raise WeftBreak(
                f"weft: the weft broke during {phase} at x={where * 1e3:.1f} mm; the weft stop motion halted the "
                f"loom (faults.weft_break={self.lc.faults.weft_break})"
            )
        dur = self.move("weft", phase, {"weft/carrier": goal}, trace=("weft/carrier",) if trace else ())
        self.carrier_side = -self.carrier_side
        return dur

    def weft_at_fell(self) -> bool:
        return self.q("sley/weft") - self.fell_z - self.lc.sley.weft_radius <= self.lc.sley.drive.tolerance

    def beat_up(self, trace: bool = False) -> float:
        """Swing the comb in, press the weft onto the fell, lift and swing out (one sley cycle)."""
        s = self.lc.sley
        t = self.move("sley", "swing in", {"sley/swing": 0.0})
        target = self.fell_z + 2 * s.weft_radius - s.overtravel  # comb edge below the top of the weft on the fell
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
        lift, fell = self.lc.arm.lift, self.fell_z
        up = lift > 0 or fell != self.ref[self.index["arm/z"]]  # the fell may have risen since the last knot
        t = self.move("arm", "lift", {"arm/z": fell + lift}) if up else 0.0
        t += self.move("arm", "travel", {"arm/x": self.geo.pair_x(k)}, trace=("arm/x",) if trace else ())
        if lift > 0:
            t += self.move("arm", "lower", {"arm/z": fell})
        return t

    def _draw(self, p: float) -> bool:
        """One fault draw. Always consumes a number, so a higher rate gives a superset of the same seed's faults."""
        return bool(self.rng.random() < p)

    def cut_pile(self, trace: bool = False) -> float:
        """The pile cutter crosses the patch (every ``cutter.every_rows`` rows)."""
        goal = -self.cutter_side * self.geo.cutter_park
        dur = self.move("cutter", "cut pile", {"cutter/blade": goal}, trace=("cutter/blade",) if trace else ())
        self.cutter_side = -self.cutter_side
        return dur

    def row_weaving(self) -> dict[str, float]:
        """Shed, weft, counter-shed, weft, beat-up, shed closed: the row before its knots.

        From the second row on, the fell stands ``loom.row_height`` higher per row already woven: the wefts
        are beaten onto the knots of the row below.
        """
        self.set_fell(self.rows_woven * self.lc.loom.row_height)
        self.rows_woven += 1
        out = {"heddle": 0.0, "weft": 0.0, "sley": 0.0}
        out["heddle"] += self.shed(+1, "open shed")
        out["weft"] += self.weft_pass("weft pass 1")
        out["heddle"] += self.shed(-1, "counter-shed")
        out["weft"] += self.weft_pass("weft pass 2")
        out["sley"] += self.beat_up()
        out["heddle"] += self.shed(0, "close shed")
        return out


__all__ = [
    "KnifeFault",
    "LoomMechanisms",
    "MechanismFault",
    "PhaseRecord",
    "Servo",
    "Trapezoid",
    "WeftBreak",
    "geneva_angle",
]
