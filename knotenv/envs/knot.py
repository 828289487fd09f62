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

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from knotenv.config import ACTION_MODES, KnotEnvConfig, make_config
from knotenv.envs import observation, warp_sheet
from knotenv.envs import pixels as pixel_hook
from knotenv.envs import randomize as rnd
from knotenv.envs.actions import ActionMap
from knotenv.envs.demo_start import DEMO_OPTIONS, DemoStart
from knotenv.envs.disturb import Disturbance
from knotenv.envs.knot_checks import DROP_DISTANCE, KNOT_RADIUS, LOOSE_TIME, SETTLE_TIME, KnotChecks
from knotenv.envs.rewards import potential, reward_terms
from knotenv.knots import catalog, stages
from knotenv.knots.catalog import KnotSpec
from knotenv.knots.hold_tests import hold_test_plan
from knotenv.sim import neighbour_knot
from knotenv.sim.actuators import Actuator, from_action, to_action
from knotenv.sim.fast import clip
from knotenv.sim.scene import GRASPS
from knotenv.sim.simulator import Simulator

# reset(options=...): the previous knot of the row and its colour (the loom's neighbour knot), and the loom's
# warps at this pair (a knotenv.envs.warp_sheet.WarpWindow: pitch, per-warp offsets and tensions); then the start
# from a demonstration state (knotenv.envs.demo_start: "start", "stage", "demo", "step")
LOOM_OPTIONS = ("neighbour_knot", "neighbour_rgba", "warps")
RESET_OPTIONS = LOOM_OPTIONS + DEMO_OPTIONS
__all__ = ["DROP_DISTANCE", "KNOT_RADIUS", "LOOSE_TIME", "RESET_OPTIONS", "SETTLE_TIME", "KnotEnv", "knot_task"]


def knot_task(env) -> KnotEnv:
    """The knot env behind ``env``: through Gymnasium wrappers, and inside the loom cycle (its ``knot_task``)."""
    u = env.unwrapped if hasattr(env, "unwrapped") else env
    return getattr(u, "knot_task", u)


class KnotEnv(KnotChecks, DemoStart, gym.Env):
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
        goal_stage: str | None = None,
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
        if goal_stage is not None:  # the kwarg (the ladder's env ids) overrides task.goal_stage
            self.base_cfg.task.goal_stage = goal_stage
        self.stage_names = stages.stage_names(self.knot)
        self.goal_index = stages.stage_index(self.knot, self.base_cfg.task.goal_stage)  # ValueError naming the stages
        # the hold tests the released knot runs, and the one that decides (knotenv.knots.hold_tests.hold_test_plan)
        self.hold_tests, self.hold_test = hold_test_plan(self.base_cfg.task.hold_test, self.knot.hold_test)
        if self.base_cfg.task.hold_test == "catalog":
            self.base_cfg.task.hold_test = self.hold_test  # resolved: the scene builds the weft for a woven test
        self.randomize = randomize
        self.fidelity = fidelity
        self.render_mode = render_mode
        self.camera = camera
        self._renderer = None
        self._knot_site, self._knot_site_z = None, None
        self._disturb = None  # level 3's disturbances of the episode (knotenv.envs.disturb), set at reset
        self.clean_obs = None  # the last state observation before level 3's tracker noise (privileged teachers)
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
        if self._demo_start_wanted(opts):  # a stored demonstration state (DemoStart) instead of the presented pile
            return self._emit(self._reset_from_demo(opts), reset=True), self._info(unstable=False)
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
        self._new_episode()
        return self._emit(self._obs(), reset=True), self._info(unstable=False)

    def _new_episode(self):
        """The episode's bookkeeping at its start, from the simulator's state now (a demo start then overwrites
        what it stored: :meth:`DemoStart._restore_book`)."""
        self._pull = None  # (before the gap: it reads whether a pull test ran)
        self._capture()
        self._knot = self._observe_knot()
        self._since_check = 0
        self._gap = self._current_gap()
        self._phi = potential(self._knot.knot_class, self._knot.wraps, False, self.cfg.task)
        self._released_since = None
        self._loose_since = None
        self._first_grasp = None
        self._pull_start = None
        self._gap_at_pull = float("nan")
        self._failure = None
        self._hold_results = {}  # each hold test that ran (knotenv.knots.hold_tests.hold_summary)
        self.demo_start = None  # where a demo start began: {"demo", "step", "row"} (DemoStart); None: a reset
        level3 = rnd.disturbed(self.randomize)
        self._disturb = (
            Disturbance(self.cfg.disturb, self.sim, self.actions, self._snap, self.np_random) if level3 else None
        )
        self._stages = self._stage_preds(False)
        self._reached = stages.highest(self._stages)

    def _stage_preds(self, success: bool) -> dict[str, bool]:
        """Each ladder stage's predicate now (:func:`knotenv.knots.stages.predicates`); ``success``: the episode
        succeeded this step (every stage up to the goal holds; a verified knot passes all)."""
        t = self.cfg.task
        goal_holds = self.goal_index == len(self.stage_names) - 1
        preds = stages.predicates(
            self.knot,
            self._knot,
            gap=self._info_gap(),
            max_gap=t.max_gap,
            seated_height=t.seated_height,
            verified=success and goal_holds,
        )
        if success and not goal_holds:
            preds.update(dict.fromkeys(self.stage_names[: self.goal_index + 1], True))
        return preds

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.maximum.reduce(np.abs(a)) <= 1.0 + 1e-6:  # false for NaN too: one test on the hot path (reason below)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"action must be finite, got {a}")
            raise ValueError(f"action must lie in [-1, 1], got min {a.min():.3g} max {a.max():.3g}")
        ctrl = self.actions.ctrl(clip(a, -1.0, 1.0))
        if self._disturb is not None:  # level 3: the drives get the targets of delay_steps steps earlier
            ctrl = self._disturb.delayed(ctrl)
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
            if self._disturb is not None:  # level 3: a grasp that just closed may hold the yarn slipped
                self._disturb.slip(self.sim, flags)
            self._refresh_knot(full=not self._snap["held"])
            if self._first_grasp is None and (flags[_GRASP_L] or flags[_GRASP_R]):
                self._first_grasp = self._snap["time"]
            self._failure = self._check_failure()
            if self._failure:
                terminated = True
            elif self.goal_index < len(self.stage_names) - 1 and self._stage_preds(False)[self.cfg.task.goal_stage]:
                success = terminated = True  # a ladder task: its goal stage holds (no pull test)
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
        else:
            self._stages = self._stage_preds(success)
        prev, self._reached = self._reached, max(self._reached, stages.highest(self._stages))
        terms = reward_terms(
            task,
            phi=phi,
            phi_prev=self._phi,
            success=success,
            failure=bool(terminated and self._failure and self._failure != "time limit"),
            max_tension=self._snap["max_tension"] if not unstable else None,
            nominal_tension=self.cfg.warp.tension,
            action=a,
            new_stages=self._reached - prev - (prev <= self.goal_index < self._reached),  # the goal: success's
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

    def _obs(self) -> np.ndarray:
        wraps = self._knot.wraps
        obs = observation.state_vector(self.sim, self._snap, wraps, self.cfg.task, self.knot_site, self.actions)
        self.clean_obs = obs  # what a privileged teacher reads (knotenv.learning.dart.PrivilegedExpert)
        if self._disturb is not None:  # level 3: the keypoints as a vision tracker would report them
            self.clean_obs = obs.copy()
            self._disturb.noisy_keypoints(obs, self.obs_layout)
        return obs

    def _emit(self, state: np.ndarray, reset: bool = False):
        """The observation in ``obs_mode``: the state vector, or camera images with or instead of it."""
        return state if self.pixel_obs is None else self.pixel_obs.observe(state, reset)

    def decode_obs(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Named observation fields in SI units (positions in world metres)."""
        return observation.decode(obs, self.obs_layout, self.sim, self.knot_site, self.cfg.task.time_limit)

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
