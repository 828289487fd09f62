"""Thin simulator wrapper: stepping, state get/set, ``dt``, grasps, instability.

Knows nothing about rewards or observations; the task layer
(:mod:`knotenv.envs.knot`) reads the accessors below.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from knotenv.config import KnotEnvConfig
from knotenv.sim import neighbour_knot, warps, weaver
from knotenv.sim.actuators import describe
from knotenv.sim.fast import clip
from knotenv.sim.grasping import GRASP_SITES, GraspLogic
from knotenv.sim.posing import inverted_u, pose_yarn
from knotenv.sim.scene import GRASPS, ScenePose, build_scene
from knotenv.sim.weft import WeftRig
from knotenv.sim.yarn import segment_lengths, segment_nodes


class _Views(NamedTuple):
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    geom_xpos: np.ndarray
    geom_xmat: np.ndarray
    eq_active: np.ndarray


_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)  # an int: numpy compares with a pybind enum 20x slower


def _equality_rows(m) -> list[int] | None:
    """Constraint rows of each equality while active (connect 3, weld 6, joint and tendon 1), or None if the model
    has an equality whose row count varies (a flex): then :meth:`Simulator.equality_forces` searches the rows."""
    per_type = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6}
    per_type |= {int(mujoco.mjtEq.mjEQ_JOINT): 1, int(mujoco.mjtEq.mjEQ_TENDON): 1}
    rows = [per_type.get(int(t)) for t in m.eq_type]
    return None if None in rows else rows


class Simulator(GraspLogic):
    """Owns one MjModel/MjData. ``dt`` is the control period (timestep × frame_skip)."""

    def __init__(self, cfg: KnotEnvConfig, pose: ScenePose | None = None, with_weft: bool | None = None):
        """``with_weft``: build the next weft for the woven hold test (default: when ``task.hold_test`` runs it)."""
        if with_weft is None:
            with_weft = cfg.task.hold_test in ("woven", "both")
        self.cfg = cfg
        self.pose = pose or ScenePose()
        self.spec = build_scene(cfg, self.pose, with_weft)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        name = mujoco.mj_name2id
        self.frame_skip = cfg.sim.frame_skip
        # the step and control period as plain floats (model.opt is a bound struct: slow to read every step)
        self._timestep = float(cfg.sim.timestep)
        self._dt = self._timestep * self.frame_skip
        self.actuator_names = tuple(f"weaver/{a}" for a in weaver.ACTUATORS)
        self.act_ids = np.array([name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in self.actuator_names])
        self.actuators = describe(m, weaver.ACTUATORS, "weaver/")
        self.ctrl_lo = np.array([a.low for a in self.actuators])
        self.ctrl_hi = np.array([a.high for a in self.actuators])
        self.ctrl_span = self.ctrl_hi - self.ctrl_lo
        self.act_joint_qpos = m.jnt_qposadr[m.actuator_trnid[self.act_ids, 0]]
        self.act_joint_dof = m.jnt_dofadr[m.actuator_trnid[self.act_ids, 0]]
        n = cfg.yarn.segments
        self.yarn_geoms = np.array([name(m, mujoco.mjtObj.mjOBJ_GEOM, f"yarn/yg{i}") for i in range(n)])
        self.yarn_bodies = m.geom_bodyid[self.yarn_geoms]
        self.weaver_contact_geoms = np.array(
            [
                g
                for g in range(m.ngeom)
                if m.geom(g).name.startswith("weaver/") and (m.geom_contype[g] or m.geom_conaffinity[g])
            ]
        )
        self.yarn_signs = np.ones((n, 1))
        self.half_seg = segment_lengths(cfg.yarn)[:, None] / 2  # (n, 1): each capsule's half length
        self.n_warps = 2 * cfg.warp.n_neighbours + 2
        self.target_warps = warps.target_indices(cfg.warp)
        self.warp_geoms = []
        for k in range(self.n_warps):
            nseg = warps.warp_segments(cfg.warp, k)
            self.warp_geoms.append(
                np.array([name(m, mujoco.mjtObj.mjOBJ_GEOM, f"loom/w{k}_g{s}") for s in range(nseg)])
            )
        self.warp_points_m = cfg.warp.target_segments + 1
        self.pin_eqs = np.array([name(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"loom/w{k}_pin") for k in range(self.n_warps)])
        self.static_warps = np.array([warps.is_static(cfg.warp, k) for k in range(self.n_warps)])
        self._static_warp_ids = np.flatnonzero(self.static_warps).tolist()
        self._eq_rows = _equality_rows(m)
        self._pin_rows = self._pin_rows_lead()
        self.grasps = {}
        for eqname, _, _ in GRASPS:
            site, jaw, end = GRASP_SITES[eqname]
            self.grasps[eqname] = (
                name(m, mujoco.mjtObj.mjOBJ_EQUALITY, eqname),
                name(m, mujoco.mjtObj.mjOBJ_SITE, site),
                m.jnt_qposadr[name(m, mujoco.mjtObj.mjOBJ_JOINT, jaw)],
                name(m, mujoco.mjtObj.mjOBJ_SITE, end),
            )
        self._pile_eqs = {self.grasps["pile_0"][0], self.grasps["pile_1"][0]}
        self._grasp_list = list(self.grasps.values())  # update_grasps reads every jaw and grasp at once
        self._grasp_eq = np.array([g[0] for g in self._grasp_list])
        self._grasp_jaw = np.array([g[2] for g in self._grasp_list])
        self.handlers = {k: name(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"handler_{k}") for k in ("0", "1", "mid")}
        self._handler_eqs = list(self.handlers.values())
        # every grasp's and handler's active flag in one read (update_grasps, held): grasps in GRASPS order, then
        # the handlers 0, 1, mid
        self._flag_eqs = np.array([*self._grasp_eq, *self._handler_eqs])
        self.neighbour_geoms = neighbour_knot.geom_ids(m)
        self._neighbour_collide = np.zeros(len(self.neighbour_geoms), bool)
        self.jaw_open = cfg.weaver.jaw_travel
        self.unstable = False
        self.max_qacc = cfg.sim.max_qacc
        self.ctrl_default = np.array([a.home for a in self.actuators])
        d = self.data
        # Views into MjData's fixed-size arrays and warning counters, made once: each attribute access builds a
        # new numpy view, and the per-step reads below are a good part of the env's own time
        # (docs/explanation/speed-levers.md).
        self._views = _Views(d.qpos, d.qvel, d.qacc, d.geom_xpos, d.geom_xmat, d.eq_active)
        w = mujoco.mjtWarning
        self._bad_state = tuple(d.warning[k] for k in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC))
        self._eq_forces, self._eq_forces_time = None, 0.0
        # the next weft, its carrier and the sley's dents (the woven hold test), if built
        self.weft = WeftRig(m, cfg, self.n_warps, self.static_warps) if with_weft else None
        self.reset()
        self._calibrate_axes()

    def _calibrate_axes(self):
        """Capsule frames from ``fromto`` may point either way; fix the signs once at rest."""
        d = self.data
        c = d.geom_xpos[self.yarn_geoms]
        ax = d.geom_xmat[self.yarn_geoms][:, 2::3]
        fwd = np.vstack([c[1:] - c[:-1], c[-1:] - c[-2:-1]])
        self.yarn_signs = np.sign(np.sum(ax * fwd, axis=1))[:, None]
        self.warp_signs = [np.sign(d.geom_xmat[g][:, 8])[:, None] for g in self.warp_geoms]
        self._warp_sampler()

    def _warp_sampler(self):
        """One matrix that takes every warp link's two end points to the (W, M) resampled centre-lines.

        Warp k's links give n_k + 1 points (each link's lower end, then the top link's upper end); a warp
        with fewer links than the target warps is linearly resampled to M points (``np.interp`` weights).
        ``warp_points`` is then one gather and one product instead of a Python loop per warp.
        """
        g = np.concatenate(self.warp_geoms)
        self._wg = g
        self._wsign = np.concatenate(self.warp_signs)
        self._wsign_half = self._wsign * self.model.geom_size[g, 1][:, None]
        n_g, m = len(g), self.warp_points_m
        t = np.linspace(0.0, 1.0, m)
        w = np.zeros((self.n_warps * m, 2 * n_g))
        o = 0
        for k, geoms in enumerate(self.warp_geoms):
            n = len(geoms)
            cols = [*range(o, o + n), n_g + o + n - 1]  # lower ends, then the top link's upper end
            s = np.linspace(0.0, 1.0, n + 1)
            for j, c in enumerate(cols):
                w[k * m : (k + 1) * m, c] = np.interp(t, s, np.eye(n + 1)[j])
            o += n
        self._wmat = w
        # yarn and warps in one gather (read_points): each capsule's axis scaled to its signed half length
        self._point_geoms = np.concatenate((self.yarn_geoms, g))
        self._point_half = np.concatenate((self.yarn_signs * self.half_seg, self._wsign_half))

    # ------------------------------------------------------------------ time and state
    @property
    def timestep(self) -> float:
        return self._timestep

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self):
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.act_joint_qpos] = self.ctrl_default
        d.ctrl[:] = 0.0
        d.ctrl[self.act_ids] = self.ctrl_default
        for eq_id, *_ in self.grasps.values():
            d.eq_active[eq_id] = 0
        self._present_pile()
        if self.weft is not None:
            self.weft.restore(m)  # (mj_forward below)
        self.noslip(self.cfg.sim.noslip_phase == "always")
        mujoco.mj_forward(m, d)
        self._eq_forces = None
        self.unstable = False

    def weft_restore(self):
        """The weft parked and the warps back in the sheet's plane (after a woven test; nothing without a weft)."""
        if self.weft is not None:
            self.weft.restore(self.model)
            mujoco.mj_forward(self.model, self.data)

    def noslip(self, on: bool):
        """Run ``sim.noslip_iterations`` noslip passes per step (``True``) or none; see ``sim.noslip_phase``."""
        self.model.opt.noslip_iterations = self.cfg.sim.noslip_iterations if on else 0

    def place_neighbour_knot(self, points: np.ndarray | None, rgba=None, collide: np.ndarray | None = None):
        """The previous knot of the row as static yarn along ``points`` (world metres), or none (``None``);
        ``collide``: which of its segments take part in contacts (default all)."""
        neighbour_knot.place(self.model, self.data, points, rgba, collide)
        n = len(self.neighbour_geoms)
        self._neighbour_collide = (
            np.zeros(n, bool) if points is None else (np.ones(n, bool) if collide is None else collide)
        )
        mujoco.mj_forward(self.model, self.data)
        self._eq_forces = None

    def neighbour_knot_contacts(self, on: bool):
        """Switch the placed neighbour knot's contacts off (``False``) or back to how it was placed."""
        if len(self.neighbour_geoms):
            neighbour_knot.set_contacts(self.model, self._neighbour_collide & on)

    def presented_points(self) -> np.ndarray:
        """Centre-line of the pile as the pile preparation system presents it (inverted U)."""
        c, w = self.cfg, self.cfg.weaver
        center = np.array([0.0, w.present_y, c.fell.z_top + w.knot_height]) + np.asarray(self.pose.yarn_offset)
        return inverted_u(segment_nodes(c.yarn), w.present_half_width, w.present_bend, center, self.pose.yarn_yaw)

    def _present_pile(self):
        """Shape the yarn and let the pile handler hold it at both ends and the middle."""
        m, d = self.model, self.data
        pose_yarn(m, d, self.presented_points())
        mujoco.mj_kinematics(m, d)
        n = self.cfg.yarn.segments
        for key, eq in self.handlers.items():
            if key == "mid":
                body, local = self.yarn_bodies[n // 2], np.zeros(3)
            else:
                site = m.site(f"yarn/end{key}").id
                body, local = m.site_bodyid[site], m.site_pos[site]
            m.eq_data[eq, 0:3] = local
            m.eq_data[eq, 3:6] = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
            d.eq_active[eq] = 1

    _STATE = mujoco.mjtState.mjSTATE_INTEGRATION

    def get_state(self) -> dict:
        size = mujoco.mj_stateSize(self.model, self._STATE)
        x = np.empty(size)
        mujoco.mj_getState(self.model, self.data, x, self._STATE)
        return {"x": x, "eq_data": self.model.eq_data.copy()}

    def set_state(self, state: dict):
        self.model.eq_data[:] = state["eq_data"]
        mujoco.mj_setState(self.model, self.data, state["x"], self._STATE)
        mujoco.mj_forward(self.model, self.data)
        self._eq_forces = None
        self.unstable = False

    # ------------------------------------------------------------------ stepping
    def set_ctrl(self, targets: np.ndarray):
        self.data.ctrl[self.act_ids] = clip(targets, self.ctrl_lo, self.ctrl_hi)

    def step(self, n: int | None = None) -> bool:
        """Advance ``n`` physics steps (default ``frame_skip``). Returns False if it went unstable."""
        if self.unstable:
            return False
        self.update_grasps()
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip if n is None else n)
        self._eq_forces = None
        if not self._finite():
            self.unstable = True
        return not self.unstable

    def _finite(self) -> bool:
        """No bad-state warning and |qacc| under ``sim.max_qacc`` after the last step.

        MuJoCo checks qpos and qvel for NaN and overflow at the start of every substep and qacc after it, and
        resets a bad state to qpos0 with a warning (which then looks fine), so the warnings are the check; a
        finite qacc under the bound keeps the last substep's integrated qpos and qvel finite.
        """
        bad = self._bad_state
        if bad[0].number or bad[1].number or bad[2].number:
            return False
        return bool(np.maximum.reduce(np.abs(self._views.qacc)) < self.max_qacc)  # False for NaN (np.max's numbers)

    # ------------------------------------------------------------------ accessors
    def yarn_points(self) -> np.ndarray:
        """(N+1, 3) yarn centre-line in world metres, from end 0 to end 1."""
        return self.read_points()[0]

    def warp_points(self) -> np.ndarray:
        """(W, M, 3) warp centre-lines, bottom to top, each resampled to M points."""
        return self.read_points()[1]

    def read_points(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`yarn_points` and :meth:`warp_points` from one gather of the capsules' frames (every env step).

        A capsule's end points are its centre ± its axis times its signed half length; the warps' ends are then
        resampled by one product (:meth:`_warp_sampler`). (Multiplying by the sign ±1 first or last gives the
        same bits.)
        """
        v, n = self._views, len(self.yarn_geoms)
        c = v.geom_xpos[self._point_geoms]
        ax = v.geom_xmat[self._point_geoms, 2::3]  # (a fancy index: a copy, scaled in place)
        ax *= self._point_half
        yarn = np.empty((n + 1, 3))
        np.subtract(c[:n], ax[:n], out=yarn[:-1])
        np.add(c[n - 1], ax[n - 1], out=yarn[-1])
        cw, aw = c[n:], ax[n:]
        warps = (self._wmat @ np.concatenate((cw - aw, cw + aw))).reshape(self.n_warps, self.warp_points_m, 3)
        return yarn, warps

    def warp_tensions(self) -> np.ndarray:
        """(W,) tension of each warp, N: magnitude of the force at its top pin.

        A static neighbour warp (``warp.neighbour_model='static'``) is rigid and has no pin: it reads as
        its configured tension (the pose's per-warp tension, else ``warp.tension``).
        """
        rows = self._pin_rows
        if rows is not None and self.data.nefc >= rows:  # the pins' rows lead efc, 3 per pin (see _pin_rows_lead)
            f = self.data.efc_force[:rows].reshape(-1, 3)
            return np.sqrt(np.add.reduce(f * f, axis=1))  # (ndarray.sum without its Python wrapper)
        out = self.equality_forces()[self.pin_eqs]
        for k in self._static_warp_ids:
            pt = self.pose.warp_tension
            out[k] = self.cfg.warp.tension if pt is None else float(pt[k])
        return out

    def _pin_rows_lead(self) -> int | None:
        """3 × warps if the warps' top pins are equalities 0, 1, ... (connects, never switched off), else None.

        MuJoCo lays out the constraint rows equalities first, in equality order (:func:`_equality_rows`), so the
        pins' forces are then the first rows of ``efc_force``: :meth:`warp_tensions` reads them without the search
        :meth:`equality_forces` does (every env step; tested against it).
        """
        p, rows = len(self.pin_eqs), self._eq_rows
        if rows is None or self._static_warp_ids or not np.array_equal(self.pin_eqs, np.arange(p)):
            return None
        return 3 * p if all(r == 3 for r in rows[:p]) else None  # (3 rows: a connect)

    def equality_forces(self) -> np.ndarray:
        """(neq,) magnitude of each equality constraint's force in the last step, N (0 when inactive).

        Computed once per :meth:`step` (the grasp logic and the env's tension reading share it); read-only.
        """
        d = self.data
        if self._eq_forces is None or self._eq_forces_time != d.time:  # the time guards against outside mj_steps
            sel = d.efc_type[: d.nefc] == _EQUALITY
            f = d.efc_force[: d.nefc][sel]
            self._eq_forces = np.sqrt(np.bincount(d.efc_id[: d.nefc][sel], weights=f * f, minlength=self.model.neq))
            self._eq_forces.flags.writeable = False
            self._eq_forces_time = d.time
        return self._eq_forces

    def joint_positions(self) -> np.ndarray:
        return self._views.qpos[self.act_joint_qpos]  # (a fancy index copies)

    def joint_velocities(self) -> np.ndarray:
        return self._views.qvel[self.act_joint_dof]

    def site(self, name: str) -> np.ndarray:
        return self.data.site(name).xpos.copy()
