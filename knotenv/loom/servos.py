"""The loom's MuJoCo model and its drives: build it, stand its warps and fell, step one phase to its goal.

Every drive is a force-limited PID servo (a motor actuator whose command is computed here each physics step)
following a trapezoidal velocity profile; :meth:`LoomServos.move` runs a phase until the *simulated* joints
have reached and settled at their goal. The phases themselves are :class:`knotenv.loom.mechanisms.LoomMechanisms`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from knotenv.loom.builder import (
    BEAT_FORCE_PER_WIDTH,
    COMB_H,
    Geometry,
    build_loom,
    carrier_drag,
    vertical_load_per_warp,
    weft_drag,
)
from knotenv.loom.config import ForceDriveLimits, LoomConfig
from knotenv.loom.drives import MechanismFault, PhaseRecord, Servo, Trapezoid, geneva_angle


def _limits(d: ForceDriveLimits) -> tuple[float, float, float, float]:
    """A drive's servo limits (force, speed, acceleration, tolerance)."""
    return d.force, d.speed, d.accel, d.tolerance


class LoomServos:
    """The compiled mechanism model, its servos and the loop that drives them (no phase state: see the subclass)."""

    def __init__(
        self,
        lc: LoomConfig,
        knots: int,
        pitch: float,
        tension: float,
        palette_size: int,
        beat_force_per_width: float = BEAT_FORCE_PER_WIDTH,
    ):
        """``beat_force_per_width``: the sley's beat-up force per metre of weft, N/m (the knot env's
        ``weft.beat_force_per_width``; :class:`knotenv.loom.builder.Geometry` gives the press its patch's share)."""
        self.lc = lc
        self.geo = Geometry(lc, knots, pitch, beat_force_per_width)
        self.tension = tension
        self.palette_size = palette_size
        self.load_per_warp = vertical_load_per_warp(tension, lc.loom.working_angle)
        self.spec = build_loom(lc, self.geo, tension, palette_size)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self._make_servos()
        self.log: list[PhaseRecord] = []
        self.loads: dict[str, float] = {}
        self.last_trace: dict[str, np.ndarray] = {}
        self.last_pile: dict = {}
        self.reset()

    def reset(self, rng: np.random.Generator | None = None):
        """The model as built, at rest (:class:`~knotenv.loom.mechanisms.LoomMechanisms` adds its phase state)."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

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
            "heddle/pinion": (h.torque, h.drive.speed / r, h.drive.accel / r, h.drive.tolerance / r),
            "weft/carrier": _limits(wc.drive),
            "sley/press": (self.geo.beat_force, s.drive.speed, s.drive.accel, s.drive.tolerance),
            "sley/swing": (self.geo.beat_force * COMB_H, s.swing_speed, s.swing_accel, 0.01),
            "arm/x": _limits(a.drive),
            "arm/z": _limits(a.drive),
            "pile/box": _limits(p.box),
            "pile/driver": (p.driver_torque, p.driver_speed * rev, p.driver_accel * rev, p.angle_tolerance),
            "pile/wheel": (1e3 * p.wheel_inertia * (rev * lc.sim.coupling_hz) ** 2, 1e9, 1e9, p.angle_tolerance),
            "cutter/blade": _limits(c.drive),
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
        there = q >= p.knife_stroke - p.knife_tolerance if goal > 0.5 * p.knife_stroke else q <= p.knife_tolerance
        return there and abs(self.qd("pile/knife")) <= p.knife_tolerance * self.lc.sim.settle_rate

    def _settled(self, must, goal_of, rate) -> bool:
        d = self.data
        for i in must:
            sv = self.servos[i]
            goal = goal_of.get(i, self.ref[i])
            if abs(d.qpos[sv.qadr] - goal) > sv.tol or abs(d.qvel[sv.dadr]) > sv.tol * rate:
                return False
        return True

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


__all__ = ["LoomServos"]
