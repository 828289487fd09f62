"""The knot task: ``knotenv/SymmetricKnot-v0`` and ``knotenv/AsymmetricKnot-v0``.

Observation: a flat float32 vector with a named layout (``env.unwrapped.obs_layout``; the fields and their
units: :mod:`knotenv.envs.observation`; ``env.unwrapped.decode_obs(obs)`` gives them in SI units).

Action: ``Box(-1, 1, (A,))``, absolute position targets over each actuator's
range (``-1`` = low end, ``+1`` = high end), in the order of ``env.unwrapped.actuators``
(:class:`knotenv.sim.actuators.Actuator`: name, kind, SI unit and range, home). For the two grip actuators
(``finger_grip``, ``pile_grip``) ``+1`` closes and ``-1`` opens. That is ``action.mode="absolute"``
(default); ``"delta"`` (or ``action_mode="delta"``) makes the action a rate-limited target step
(:mod:`knotenv.envs.actions`).

Episode: terminates on verified success (the env runs the pull test itself once
every gripper has let go and the target knot is seated and still) or on an
unrecoverable failure; truncates at ``task.time_limit`` or on instability
(``info["unstable"]``).

Reset options (``RESET_OPTIONS``), all optional, used by the loom env: ``neighbour_knot`` (the previous
knot of the row, a :meth:`KnotEnv.knot_shape`; needs ``fell.neighbour_knot``) with ``neighbour_rgba``,
and ``warps``, the loom's warps around this pair (:class:`knotenv.envs.warp_sheet.WarpWindow`), which
replace the episode's own draw of the pitch, the warp offsets and the tensions.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from knotenv.config import ACTION_MODES, KnotEnvConfig, make_config
from knotenv.envs import observation, warp_sheet
from knotenv.envs import pixels as pixel_hook
from knotenv.envs import randomize as rnd
from knotenv.envs.actions import ActionMap
from knotenv.envs.rewards import potential, reward_terms
from knotenv.envs.weaver_clear import move_weaver_clear
from knotenv.knots import catalog
from knotenv.knots.catalog import KnotSpec
from knotenv.knots.pulltest import CLEARANCE, PullResult, pull_test, weaver_clearance
from knotenv.knots.state import KnotState, knot_gap, knot_wraps, observe_knot, with_wraps
from knotenv.sim import neighbour_knot
from knotenv.sim.actuators import Actuator, from_action, to_action
from knotenv.sim.fast import clip
from knotenv.sim.scene import GRASPS
from knotenv.sim.simulator import Simulator

SETTLE_TIME = 0.06  # s the released, seated knot must stay so before the pull test
KNOT_RADIUS = 2.5e-3  # m: yarn within this xy distance of a target warp belongs to the knot
DROP_DISTANCE = 0.03  # m: a yarn point this far from the knot site means the yarn is lost
LOOSE_TIME = 0.3  # s a yarn may lie released and unknotted before the episode fails
# reset(options=...): the previous knot of the row and its colour (the loom's neighbour knot), and the loom's
# warps at this pair (a knotenv.envs.warp_sheet.WarpWindow: pitch, per-warp offsets and tensions)
RESET_OPTIONS = ("neighbour_knot", "neighbour_rgba", "warps")


def knot_task(env) -> KnotEnv:
    """The knot env behind ``env``: through Gymnasium wrappers, and inside the loom cycle (its ``knot_task``)."""
    u = env.unwrapped if hasattr(env, "unwrapped") else env
    return getattr(u, "knot_task", u)


class KnotEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    # Called with the simulator during the pull test (``pull_test(on_step=...)``); a recorder sets it to
    # log the pull, which happens inside one env step. It must only read the simulation.
    pull_hook = None

    def __init__(
        self,
        target: str = "symmetric",
        randomize: int = 0,
        fidelity: str = "standard",
        config: Any = None,
        render_mode: str | None = None,
        camera: str = "closeup",
        obs_mode: str = "state",
        pixels: Any = None,
        action_mode: str | None = None,
    ):
        if randomize not in rnd.LEVELS:
            raise ValueError(f"randomize={randomize!r} is not allowed; choose one of {sorted(rnd.LEVELS)}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not allowed; choose None or 'rgb_array'")
        self.knot: KnotSpec = catalog.get(target)  # raises ValueError naming the catalogued knots
        self.base_cfg: KnotEnvConfig = make_config(config, fidelity=fidelity)
        self.base_cfg.task.target = target
        if action_mode is not None:  # the kwarg overrides action.mode
            if action_mode not in ACTION_MODES:
                raise ValueError(f"action_mode={action_mode!r} is not allowed; choose one of {list(ACTION_MODES)}")
            self.base_cfg.action.mode = action_mode
        self.randomize = randomize
        self.fidelity = fidelity
        self.render_mode = render_mode
        self.camera = camera
        self._renderer = None
        self._knot_site, self._knot_site_z = None, None
        self.cfg = self.base_cfg
        self.sim = Simulator(self.cfg)
        t = self.cfg.task
        self.obs_layout = observation.make_layout(
            len(self.actuators), len(GRASPS), t.yarn_keypoints, t.warp_keypoints, t.learning_obs
        )
        self.actions = ActionMap(self.actuators, self.cfg.action, self.dt)
        n_obs = max(s.stop for s in self.obs_layout.values())
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (len(self.actuators),), np.float32)
        self.pixel_obs = pixel_hook.attach(self, obs_mode, pixels)  # None for obs_mode="state"

    @property
    def action_mode(self) -> str:
        return self.cfg.action.mode

    @property
    def actuators(self) -> tuple[Actuator, ...]:
        """The public drive description (names, kinds, SI ranges, home targets), in action order."""
        return self.sim.actuators

    @property
    def target_warps(self) -> tuple[int, int]:
        return self.sim.target_warps

    @property
    def knot_site(self) -> np.ndarray:
        """Where the knot is tied: above the pair's middle at ``weaver.knot_height`` over the fell (read-only)."""
        z = self.cfg.fell.z_top + self.cfg.weaver.knot_height
        site = self._knot_site
        if site is None or self._knot_site_z != z:  # (a float compare: this runs several times a step)
            site = self._knot_site = np.array([0.0, 0.0, z])
            site.flags.writeable = False
            self._knot_site_z = z
        return site

    @property
    def dt(self) -> float:
        return self.sim.dt

    def yarn_points(self) -> np.ndarray:
        return self.sim.yarn_points()

    def warp_points(self) -> np.ndarray:
        return self.sim.warp_points()

    # ------------------------------------------------------------------ action mapping
    def action_to_ctrl(self, action: np.ndarray) -> np.ndarray:
        """Normalized action → SI actuator targets (grips: +1 closes)."""
        return from_action(self.actuators, action)

    def ctrl_to_action(self, ctrl: np.ndarray) -> np.ndarray:
        """SI actuator targets → normalized action, clipped to [-1, 1]."""
        return to_action(self.actuators, ctrl)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        opts = options or {}
        unknown = sorted(set(opts) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; allowed: {', '.join(RESET_OPTIONS)}")
        if opts.get("neighbour_knot") is not None and not self.base_cfg.fell.neighbour_knot:
            raise ValueError("options['neighbour_knot'] needs a scene built with fell.neighbour_knot=True")
        cfg, pose = rnd.sample(self.base_cfg, self.randomize, self.np_random)
        window = opts.get("warps")
        if window is not None:  # the loom's warps at this pair replace the env's own pitch, offsets, tensions
            window = warp_sheet.as_window(window)
            cfg, pose = warp_sheet.apply_window(cfg, pose, window)
        if self.randomize or self.sim.unstable or cfg is not self.cfg:
            self.cfg = cfg
            self.sim = Simulator(cfg, pose)
            self._renderer = None
        else:
            self.sim.reset()
        self.actions = ActionMap(self.actuators, self.cfg.action, self.dt)
        left = -2.0 * self.cfg.warp.pitch if window is None else window.left_pair_x
        self._place_neighbour(opts.get("neighbour_knot"), opts.get("neighbour_rgba"), left)
        self._capture()
        self._knot = self._observe_knot()
        self._since_check = 0
        self._gap = self._current_gap()
        self._phi = potential(self._knot.knot_class, self._knot.wraps, False, self.cfg.task)
        self._released_since = None
        self._loose_since = None
        self._first_grasp = None
        self._pull = None
        self._pull_start = None
        self._gap_at_pull = float("nan")
        self._failure = None
        return self._emit(self._obs(), reset=True), self._info(unstable=False)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.maximum.reduce(np.abs(a)) <= 1.0 + 1e-6:  # false for NaN too: one test on the hot path (reason below)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"action must be finite, got {a}")
            raise ValueError(f"action must lie in [-1, 1], got min {a.min():.3g} max {a.max():.3g}")
        ctrl = self.actions.ctrl(clip(a, -1.0, 1.0))
        self.sim.set_ctrl(ctrl)
        ok = self.sim.step()
        task = self.cfg.task
        terminated = truncated = False
        success = False
        if not ok:
            truncated = True
            self._failure = "unstable"
        else:
            self._capture()
            flags = self._snap["flags"]
            self._refresh_knot(full=not self._snap["held"])
            if self._first_grasp is None and (flags[_GRASP_L] or flags[_GRASP_R]):
                self._first_grasp = self._snap["time"]
            self._failure = self._check_failure()
            if self._failure:
                terminated = True
            elif self._ready_for_pull():
                res = self._clear_and_pull()
                self._pull = res
                self._capture()
                if res.unstable:
                    truncated, self._failure = True, "unstable"
                else:
                    self._knot = res.after
                    tight = self._gap_at_pull <= task.max_gap
                    success = res.holds and res.class_before == task.target and tight
                    terminated = True
                    if not success:
                        if res.class_before != task.target:
                            self._failure = f"wrong class: {res.class_before}"
                        elif not res.holds:
                            self._failure = f"pull test: {res.reason}"
                        else:
                            self._failure = (
                                f"knot too loose: gap {self._gap_at_pull * 1e3:.2f} mm > {task.max_gap * 1e3:.2f} mm"
                            )
            if not (terminated or truncated) and self._snap["time"] >= task.time_limit - 1e-9:
                truncated = True
                self._failure = "time limit"
            if (terminated or truncated) and self._pull is None and self._since_check:
                self._refresh_knot(full=True)  # the last step reports the knot as it is
        unstable = self._failure == "unstable"
        seated = self._knot.height < task.seated_height
        phi = potential(self._knot.knot_class, self._knot.wraps, seated, task)
        if unstable:
            phi = self._phi
        terms = reward_terms(
            task,
            phi=phi,
            phi_prev=self._phi,
            success=success,
            failure=bool(terminated and self._failure and self._failure != "time limit"),
            max_tension=self._snap["max_tension"] if not unstable else None,
            nominal_tension=self.cfg.warp.tension,
            action=a,
        )
        self._phi = phi
        reward = float(sum(terms.values()))
        info = self._info(unstable=unstable)
        info["reward_terms"] = terms
        info["is_success"] = bool(success)
        if terminated or truncated:
            info["failure_reason"] = None if success else self._failure
            if not unstable:
                info["knot_shape"] = self.knot_shape()
        return self._emit(self._obs()), reward, terminated, truncated, info

    # ------------------------------------------------------------------ the row: the knot beside
    def knot_shape(self) -> np.ndarray:
        """The yarn centre-line relative to this knot's pair ((n+1, 3), x from the pair's middle, z from the
        fell): what the next knot of the row gets as ``options["neighbour_knot"]``."""
        return self.sim.yarn_points() - np.array([0.0, 0.0, self.cfg.fell.z_top])

    def _place_neighbour(self, shape, rgba, pair_x: float):
        """Lay the previous knot of the row (``shape``, a :meth:`knot_shape`) on the pair to the left, whose
        middle is at ``pair_x``; without it, the scene's neighbour-knot capsules (if any) are switched off."""
        if not self.cfg.fell.neighbour_knot:
            return
        c = self.cfg
        points, collide = neighbour_knot.beside(shape, pair_x, c.fell.z_top, c.task.seated_height)
        self.sim.place_neighbour_knot(points, rgba, collide)

    # ------------------------------------------------------------------ internals
    def _capture(self):
        """Read the simulator once per env step; every later use in the step shares this snapshot."""
        s = self.sim
        yarn, warps = s.read_points()
        flags = s.eq_flags()
        tensions = s.warp_tensions().tolist()  # W Python floats: the checks below take their max, info two
        self._snap = {
            "yarn": yarn,
            "warps": warps,
            "tensions": tensions,
            "max_tension": max(tensions),
            "flags": flags,  # Simulator.eq_flags: the grasps in GRASPS order, then the handlers
            "held": s.held(flags),  # any grasp or handler on
            "time": s.time,  # sim time, s
        }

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
        res = pull_test(
            sim,
            task.pull_force,
            task.pull_duration,
            task.seat_tolerance,
            KNOT_RADIUS,
            ramp=task.pull_ramp,
            seated_height=task.seated_height,
            max_creep=task.pull_max_creep,
            on_step=self.pull_hook,
        )
        return dataclasses.replace(res, duration=sim.time - t0)

    def _obs(self) -> np.ndarray:
        wraps = self._knot.wraps
        return observation.state_vector(self.sim, self._snap, wraps, self.cfg.task, self.knot_site, self.actions)

    def _emit(self, state: np.ndarray, reset: bool = False):
        """The observation in ``obs_mode``: the state vector, or camera images with or instead of it."""
        return state if self.pixel_obs is None else self.pixel_obs.observe(state, reset)

    def decode_obs(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Named observation fields in SI units (positions in world metres)."""
        return observation.decode(obs, self.obs_layout, self.sim, self.knot_site, self.cfg.task.time_limit)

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
            "warp_pitch": float(self.cfg.warp.pitch),
            "warp_tension": [self._snap["tensions"][k] for k in self.sim.target_warps] if not unstable else [],
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.sim.model, 480, 640)
        self._renderer.update_scene(self.sim.data, camera=self.camera)
        return self._renderer.render()

    def close(self):
        if self.pixel_obs is not None:
            self.pixel_obs.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


# the step's flag list (Simulator.eq_flags): the grasps in GRASPS order, then the handlers
_GRASP_L, _GRASP_R = (next(i for i, (name, *_) in enumerate(GRASPS) if name == g) for g in ("grasp_l", "grasp_r"))
