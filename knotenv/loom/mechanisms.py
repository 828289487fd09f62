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

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from knotenv.loom.builder import (
    COMB_H,
    PARK_CLEAR,
    Geometry,
    build_loom,
    carrier_drag,
    vertical_load_per_warp,
    weft_drag,
)
from knotenv.loom.config import LoomConfig


class MechanismFault(RuntimeError):
    """A mechanism phase did not reach its goal in ``sim.phase_timeout`` of simulated time (or a detected fault).

    ``cause`` names it for the failure counts: ``"timeout"``, ``"weft_break"`` or ``"knife"``.
    """

    cause = "timeout"


class WeftBreak(MechanismFault):
    """The weft broke during a pass; the weft stop motion halted the loom (``faults.weft_break``)."""

    cause = "weft_break"


class KnifeFault(MechanismFault):
    """The knife jammed on every retry (``faults.knife_fail``, ``faults.knife_retries``); the loom halted."""

    cause = "knife"


def geneva_angle(phi: float, n: int) -> tuple[float, float]:
    """Wheel angle and d(wheel)/d(driver) of an external Geneva drive with ``n`` slots.

    The driver starts in dwell at ``phi = 0``; each revolution indexes the wheel by
    2π/n, the pin being engaged for ``|phi mod 2π − π| < π/2 − π/n``.
    """
    lam = math.sin(math.pi / n)
    turns = math.floor(phi / (2 * math.pi))
    psi = phi - 2 * math.pi * turns - math.pi
    half = math.pi / 2 - math.pi / n
    base = turns * 2 * math.pi / n
    if psi <= -half:
        return base, 0.0
    if psi >= half:
        return base + 2 * math.pi / n, 0.0
    beta = math.atan2(lam * math.sin(psi), 1.0 - lam * math.cos(psi))
    dbeta = lam * (math.cos(psi) - lam) / (1.0 - 2 * lam * math.cos(psi) + lam * lam)
    return base + math.pi / n + beta, dbeta


@dataclass
class Trapezoid:
    """Trapezoidal (or triangular) velocity profile from q0 to q1."""

    q0: float
    q1: float
    vmax: float
    amax: float

    def __post_init__(self):
        d = abs(self.q1 - self.q0)
        self.sign = 1.0 if self.q1 >= self.q0 else -1.0
        if d <= self.vmax**2 / self.amax:
            self.ta = math.sqrt(d / self.amax)
            self.vp = self.amax * self.ta
            self.tc = 0.0
        else:
            self.ta = self.vmax / self.amax
            self.vp = self.vmax
            self.tc = (d - self.vmax * self.ta) / self.vmax
        self.duration = 2 * self.ta + self.tc

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Position, velocity and acceleration of the profile at time ``t``."""
        a, ta, tc, vp = self.amax, self.ta, self.tc, self.vp
        if t <= 0:
            return self.q0, 0.0, 0.0
        if t >= self.duration:
            return self.q1, 0.0, 0.0
        if t < ta:
            s, v, acc = 0.5 * a * t * t, a * t, a
        elif t < ta + tc:
            s, v, acc = 0.5 * a * ta * ta + vp * (t - ta), vp, 0.0
        else:
            tr = self.duration - t
            s, v, acc = abs(self.q1 - self.q0) - 0.5 * a * tr * tr, a * tr, -a
        return self.q0 + self.sign * s, self.sign * v, self.sign * acc


@dataclass
class Servo:
    name: str
    qadr: int
    dadr: int
    act: int
    mass: float  # effective inertia seen by the drive (kg or kg·m²)
    limit: float  # force / torque limit
    vmax: float
    amax: float
    tol: float


@dataclass
class PhaseRecord:
    mechanism: str
    phase: str
    start: float  # s, mechanism-model clock
    duration: float  # s


# ------------------------------------------------------------------------------------------ simulator
class LoomMechanisms:
    """Runs the mechanism phases; every duration is simulated time until the goal is reached."""

    def __init__(self, lc: LoomConfig, knots: int, pitch: float, tension: float, palette_size: int):
        self.lc = lc
        self.geo = Geometry(lc, knots, pitch)
        self.tension = tension
        self.palette_size = palette_size
        self.load_per_warp = vertical_load_per_warp(tension, lc.loom.working_angle)
        self.spec = build_loom(lc, knots, pitch, tension, palette_size)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self._make_servos()
        self.log: list[PhaseRecord] = []
        self.loads: dict[str, float] = {}
        self.last_trace: dict[str, np.ndarray] = {}
        self.last_pile: dict = {}
        self.reset()

    def set_warps(self, x: np.ndarray, tension: np.ndarray):
        """Stand each warp at its own ``x`` (m, loom frame) and pull it with its own ``tension`` (N).

        Edits the compiled model in place (the warp sites, the tensioners, the drag the warps put on the
        weft and on the carrier's wheels, from the mean tension); :meth:`reset` then starts from it.
        """
        m, g, lc = self.model, self.geo, self.lc
        x, tension = np.asarray(x, dtype=float), np.asarray(tension, dtype=float)
        if x.shape != (g.n_warps,) or tension.shape != (g.n_warps,):
            raise ValueError(f"set_warps needs {g.n_warps} warp positions and tensions, got {x.shape}, {tension.shape}")
        g.warp_x = x.copy()
        for j in range(g.n_warps):
            for s in ("fell", "eye", "beam"):
                m.site_pos[m.site(f"warp/w{j}_{s}").id, 0] = x[j]
            m.actuator_biasprm[m.actuator(f"warp/w{j}_tension").id, 0] = -tension[j]
        self.tension = float(np.mean(tension))
        self.load_per_warp = vertical_load_per_warp(self.tension, lc.loom.working_angle)
        carrier = m.jnt_dofadr[m.joint("weft/carrier").id]
        m.dof_frictionloss[carrier] = carrier_drag(lc, self.load_per_warp)
        m.dof_frictionloss[self.weft_d] = weft_drag(lc, self.load_per_warp, g.n_warps)

    # ---------------------------------------------------------------- setup
    def _make_servos(self):
        lc, m = self.lc, self.model
        h, wc, s, a, p, c = lc.heddle, lc.weft, lc.sley, lc.arm, lc.pile, lc.cutter
        r = h.pinion_radius
        rev = 2 * math.pi
        spec = {  # name: (limit, vmax, amax, tolerance) in joint units
            "heddle/pinion": (h.torque, h.speed / r, h.accel / r, h.tolerance / r),
            "weft/carrier": (wc.force, wc.speed, wc.accel, wc.tolerance),
            "sley/press": (s.force, s.speed, s.accel, s.tolerance),
            "sley/swing": (s.force * COMB_H, s.swing_speed, s.swing_accel, 0.01),
            "arm/x": (a.force, a.speed, a.accel, a.tolerance),
            "arm/z": (a.force, a.speed, a.accel, a.tolerance),
            "pile/box": (p.box_force, p.box_speed, p.box_accel, p.tolerance),
            "pile/driver": (p.driver_torque, p.driver_speed * rev, p.driver_accel * rev, p.angle_tolerance),
            "pile/wheel": (1e3 * p.wheel_inertia * (rev * lc.sim.coupling_hz) ** 2, 1e9, 1e9, p.angle_tolerance),
            "cutter/blade": (c.force, c.speed, c.accel, c.tolerance),
        }
        # Inertia each drive sees: the mass-matrix diagonal at home (armature included); the
        # pinion also moves both racks through the gear equalities.
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        inertia = {}
        for name in spec:
            dof = m.jnt_dofadr[m.joint(name).id]
            inertia[name] = float(full[dof, dof])
        for side in ("front", "back"):
            dof = m.jnt_dofadr[m.joint(f"heddle/{side}").id]
            inertia["heddle/pinion"] += float(full[dof, dof]) * r**2
        self.servos: list[Servo] = []
        for name, (lim, vmax, amax, tol) in spec.items():
            j = m.joint(name).id
            self.servos.append(
                Servo(
                    name,
                    int(m.jnt_qposadr[j]),
                    int(m.jnt_dofadr[j]),
                    m.actuator(name).id,
                    inertia[name],
                    lim,
                    vmax,
                    amax,
                    tol,
                )
            )
        self.index = {sv.name: i for i, sv in enumerate(self.servos)}
        n = len(self.servos)
        w = np.full(n, 2 * math.pi * lc.sim.servo_hz)
        w[self.index["pile/wheel"]] = 2 * math.pi * lc.sim.coupling_hz
        mass = np.array([sv.mass for sv in self.servos])
        self.mass = mass
        self.damping = np.array([m.dof_damping[sv.dadr] for sv in self.servos])  # known viscous friction
        self.kp = mass * w**2
        self.kv = 2.0 * mass * w
        self.ki = self.kp * w / 4.0  # the integral removes the static load error (warps, friction)
        self.limit = np.array([sv.limit for sv in self.servos])
        self.qadr = np.array([sv.qadr for sv in self.servos])
        self.dadr = np.array([sv.dadr for sv in self.servos])
        self.acts = np.array([sv.act for sv in self.servos])
        m.actuator_gainprm[self.acts, 0] = self.kp
        m.actuator_biasprm[self.acts, 0] = 0.0
        m.actuator_biasprm[self.acts, 1] = -self.kp
        m.actuator_biasprm[self.acts, 2] = -self.kv
        self.weft_q = m.jnt_qposadr[m.joint("sley/weft").id]
        self.weft_d = m.jnt_dofadr[m.joint("sley/weft").id]
        self._wheel, self._driver = self.index["pile/wheel"], self.index["pile/driver"]
        self.knife_act = m.actuator("pile/knife").id
        self.knife_jnt = m.joint("pile/knife").id
        self._fell_base = {  # what stands on the fell, as built (fell at 0)
            "weft_range": m.jnt_range[m.joint("sley/weft").id].copy(),
            "press_range": m.jnt_range[m.joint("sley/press").id].copy(),
            "bodies": {b: float(m.body_pos[m.body(b).id, 2]) for b in ("weft/carrier_b", "cutter/blade_b")},
            "fell_geom": float(m.geom_pos[m.geom("fell").id, 2]),
        }
        self.fell_z = 0.0

    def set_fell(self, z: float):
        """The fell (the top of the woven carpet, onto which the next weft is beaten) at ``z`` m above where
        the patch started.

        Everything that works at the fell follows it: the weft's stop and insertion height, the sley's
        press stroke, the arm's working height, the carrier and the cutter, the fell and the warps' lower
        ends (so the warp legs to the heddle shorten). Edits the model in place.
        """
        m, b = self.model, self._fell_base
        self.fell_z = float(z)
        m.jnt_range[m.joint("sley/weft").id] = b["weft_range"] + z
        m.jnt_range[m.joint("sley/press").id, 1] = b["press_range"][1] + z
        for body, z0 in b["bodies"].items():
            m.body_pos[m.body(body).id, 2] = z0 + z
        m.geom_pos[m.geom("fell").id, 2] = b["fell_geom"] + z
        for j in range(self.geo.n_warps):
            m.site_pos[m.site(f"warp/w{j}_fell").id, 2] = z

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

    @property
    def time(self) -> float:
        return float(self.data.time)

    def q(self, joint: str) -> float:
        """Simulated position of any joint of the model (m or rad)."""
        return float(self.data.qpos[self.model.jnt_qposadr[self.model.joint(joint).id]])

    def qd(self, joint: str) -> float:
        return float(self.data.qvel[self.model.jnt_dofadr[self.model.joint(joint).id]])

    def actuator_force(self, name: str) -> float:
        return float(self.data.actuator_force[self.servos[self.index[name]].act])

    # ---------------------------------------------------------------- core loop
    def _control(self):
        d = self.data
        # The Geneva wheel follows the simulated driver through the pin–slot law.
        phi = float(d.qpos[self.qadr[self._driver]])
        n = self.lc.pile.handlings
        beta, dbeta = geneva_angle(phi, n)
        if self._slip_from is not None:  # a slipping index: the wheel is carried two slots for one driver turn
            beta0 = geneva_angle(self._slip_from, n)[0]
            beta, dbeta = 2.0 * beta - beta0, 2.0 * dbeta
        self.ref[self._wheel] = beta + self.wheel_offset
        self.refd[self._wheel] = dbeta * float(d.qvel[self.dadr[self._driver]])
        e = self.ref - d.qpos[self.qadr]
        dt = self.model.opt.timestep
        self.integ = np.clip(self.integ + e * dt, -self.limit / self.ki, self.limit / self.ki)
        # MuJoCo applies kp·(ctrl − q) − kv·q̇ (clamped to the force limit); shifting the command
        # adds the feed-forward kv·q̇_ref + I·q̈_ref and the integral ki·∫e.
        ff = (self.kv + self.damping) * self.refd + self.mass * self.refdd + self.ki * self.integ
        d.ctrl[self.acts] = self.ref + ff / self.kp
        d.ctrl[self.knife_act] = self.knife_cmd

    def move(
        self,
        mechanism: str,
        phase: str,
        goals: dict[str, float],
        until: Callable[[], bool] | None = None,
        settle: tuple[str, ...] | None = None,
        trace: tuple[str, ...] = (),
        timeout: float | None = None,
        on_timeout: str = "raise",
    ) -> float:
        """Drive ``goals`` (servo → target) along trapezoidal profiles until reached; return the sim time taken.

        ``settle``: the servos that must settle at their goal (default all of ``goals``);
        ``until``: an extra condition on the simulated state (e.g. the weft at the fell).
        The goal ``"pile/knife"`` (0 = open stop, ``knife_stroke`` = closed stop) switches the
        knife cylinder instead of a servo. ``timeout`` (default ``sim.phase_timeout``) is counted after the
        planned profiles end; ``on_timeout="return"`` ends the phase there instead of raising (the phase is
        logged as ``"<phase> (failed)"``); ``self.reached`` tells which.
        """
        m, d = self.model, self.data
        goals = dict(goals)
        knife_goal = goals.pop("pile/knife", None)
        idx = [self.index[k] for k in goals]
        profiles = [
            Trapezoid(float(self.ref[i]), float(v), self.servos[i].vmax, self.servos[i].amax)
            for i, v in zip(idx, goals.values(), strict=True)
        ]
        self.integ[idx] = 0.0
        must = [self.index[k] for k in (goals if settle is None else settle)]
        if "pile/driver" in goals:
            must.append(self._wheel)
        goal_of = dict(zip(idx, goals.values(), strict=True))
        conds = [until] if until is not None else []
        if knife_goal is not None:
            f = self.lc.pile.knife_force
            self.knife_cmd = f if knife_goal > 0.5 * self.lc.pile.knife_stroke else -f
            conds.append(lambda: self._knife_at(knife_goal))
        t_end = max((p.duration for p in profiles), default=0.0)
        t0 = d.time
        timeout = self.lc.sim.phase_timeout if timeout is None else timeout
        self.reached = True
        rate = self.lc.sim.settle_rate
        names = tuple(trace)
        rows: list[list[float]] = []
        while True:
            t = d.time - t0
            for i, p in zip(idx, profiles, strict=True):
                self.ref[i], self.refd[i], self.refdd[i] = p(t)
            self._control()
            mujoco.mj_step(m, d)
            if names:
                rows.append([d.time - t0, *(self.q(n) for n in names)])
            t = d.time - t0
            if t >= t_end and self._settled(must, goal_of, rate) and all(c() for c in conds):
                break
            if t > t_end + timeout:
                if on_timeout == "return":
                    self.reached = False
                    phase = f"{phase} (failed)"
                    break
                state = ", ".join(
                    f"{self.servos[i].name}={d.qpos[self.qadr[i]]:.5g} (goal {goal_of.get(i, self.ref[i]):.5g})"
                    for i in must
                )
                if knife_goal is not None:
                    state += f", pile/knife={self.q('pile/knife'):.5g} (goal {knife_goal:.5g})"
                raise MechanismFault(
                    f"{mechanism}: {phase} did not reach its goal within sim.phase_timeout={timeout} s ({state})"
                )
        for i, v in goal_of.items():  # hold the goal from now on
            self.ref[i], self.refd[i], self.refdd[i] = v, 0.0, 0.0
        if names:
            arr = np.asarray(rows)
            self.last_trace = {"t": arr[:, 0], **{n: arr[:, k + 1] for k, n in enumerate(names)}}
        dur = float(d.time - t0)
        self.log.append(PhaseRecord(mechanism, phase, float(t0), dur))
        return dur

    def _knife_at(self, goal: float) -> bool:
        """The knife rests on the stop of ``goal`` (closed: at or beyond the stroke; open: at or below 0)."""
        p = self.lc.pile
        q = self.q("pile/knife")
        there = q >= p.knife_stroke - p.tolerance if goal > 0.5 * p.knife_stroke else q <= p.tolerance
        return there and abs(self.qd("pile/knife")) <= p.tolerance * self.lc.sim.settle_rate

    def _settled(self, must, goal_of, rate) -> bool:
        d = self.data
        for i in must:
            sv = self.servos[i]
            goal = goal_of.get(i, self.ref[i])
            if abs(d.qpos[sv.qadr] - goal) > sv.tol or abs(d.qvel[sv.dadr]) > sv.tol * rate:
                return False
        return True

    # ---------------------------------------------------------------- phases (thesis work order, Fig. 6.26)
    def shed(self, sense: int, phase: str, trace: bool = False) -> float:
        """Heddle to ``sense`` = +1 (shed), -1 (counter-shed) or 0 (closed, warps in one plane)."""
        r, tol = self.lc.heddle.pinion_radius, self.lc.heddle.tolerance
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
        return self.q("sley/weft") - self.fell_z - self.lc.sley.weft_radius <= self.lc.sley.tolerance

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
        aligned = 0 <= tube < self.palette_size and abs(box - tube * p.tube_pitch) <= p.tolerance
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

    def render(
        self,
        width: int = 900,
        height: int = 600,
        azimuth: float = -65.0,
        elevation: float = -18.0,
        distance: float = 0.36,
        lookat=(0.0, 0.0, 0.08),
    ) -> np.ndarray:
        """An RGB picture of the mechanism model as it stands (needs ``MUJOCO_GL=egl`` when headless)."""
        cam = mujoco.MjvCamera()
        cam.lookat[:] = lookat
        cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
        with mujoco.Renderer(self.model, height, width) as r:
            r.update_scene(self.data, camera=cam)
            return r.render()
