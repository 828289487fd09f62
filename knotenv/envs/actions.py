"""Action modes: how a normalized action in [-1, 1] becomes the actuators' SI position targets.

* ``absolute`` (default): the action is the target over each actuator's range
  (:func:`knotenv.sim.actuators.from_action`), exactly as before; the scripted plans and the
  residual use it. With ``action.slew_limit`` the applied target follows the commanded one at
  most at the drive speeds below (off by default, so the scripted trajectories are unchanged).
* ``delta``: the action is a target *velocity*: each step moves each target by
  ``action × speed × dt`` (``dt`` the control period), starting from the home targets at reset and
  clipped to the range. ``0`` holds, ``±1`` moves at the drive's full speed; for the grips ``+1``
  closes, as in absolute mode. A uniform random action then moves a drive by at most one
  speed × dt per step instead of across its whole range, which is what threw the ×300-mass yarn
  into the warps and the comb on the first step (issue #15).

The speeds (``ActionConfig``: m/s for slides and jaws, rad/s for hinges) are grouped by mechanism.
"""

from __future__ import annotations

import numpy as np

from knotenv.config import ACTION_MODES, ActionConfig
from knotenv.sim.actuators import GRIP, HINGE, Actuator, from_action, to_action
from knotenv.sim.fast import clip


def speed_field(a: Actuator) -> str:
    """The ``ActionConfig`` field that holds the speed of drive ``a``."""
    if a.kind == GRIP:
        return "grip_speed"
    if a.kind == HINGE:
        return "finger_rot_speed"
    for prefix, name in (("arm_", "arm_speed"), ("spreader_", "spreader_speed"), ("finger_", "finger_speed")):
        if a.name.startswith(prefix):
            return name
    if a.name == "pile_reach":
        return "pile_speed"
    raise ValueError(f"actuator {a.name!r} has no speed field in ActionConfig")


def speeds(actuators: tuple[Actuator, ...], cfg: ActionConfig) -> np.ndarray:
    """SI target speed of each actuator (m/s or rad/s), in action order."""
    return np.array([getattr(cfg, speed_field(a)) for a in actuators])


class ActionMap:
    """Turns each step's action into SI targets; holds the current targets between steps."""

    def __init__(self, actuators: tuple[Actuator, ...], cfg: ActionConfig, dt: float, mode: str | None = None):
        mode = cfg.mode if mode is None else mode
        if mode not in ACTION_MODES:
            raise ValueError(f"action_mode={mode!r} is not allowed; choose one of {list(ACTION_MODES)}")
        self.actuators = actuators
        self.mode = mode
        self.slew = bool(cfg.slew_limit) and mode == "absolute"
        self.lo = np.array([a.low for a in actuators])
        self.hi = np.array([a.high for a in actuators])
        self.home = np.array([a.home for a in actuators])
        self.sign = np.array([-1.0 if a.closes_at_low else 1.0 for a in actuators])
        self.max_step = speeds(actuators, cfg) * dt  # SI target change per env step
        self.target = self.home.copy()

    def reset(self) -> None:
        self.target = self.home.copy()

    def ctrl(self, action: np.ndarray) -> np.ndarray:
        """SI targets for this step's action (in [-1, 1]); updates the held targets."""
        a = np.asarray(action, dtype=np.float64)
        if self.mode == "delta":
            new = clip(self.target + self.sign * a * self.max_step, self.lo, self.hi)
        else:
            new = from_action(self.actuators, a)
            if self.slew:
                new = self.target + clip(new - self.target, -self.max_step, self.max_step)
        self.target = new
        return new

    def rest_action(self) -> np.ndarray:
        """The action that keeps the drives where they are at reset: home targets, or zero speed."""
        if self.mode == "delta":
            return np.zeros(len(self.actuators), dtype=np.float32)
        return to_action(self.actuators, self.home).astype(np.float32)

    def normalized_targets(self) -> np.ndarray:
        """The held targets normalized to [-1, 1] over each range, like ``joint_pos`` (the ``ctrl_target`` field)."""
        return 2.0 * (self.target - self.lo) / (self.hi - self.lo) - 1.0


class DeltaFromAbsolute:
    """Drive a delta-mode env with a policy that gives absolute actions (e.g. a scripted plan).

    Each step asks for the target step that moves the held targets to the absolute policy's targets, clipped
    to [-1, 1]: within the drive speeds it replays the plan exactly, beyond them it follows at full speed.
    """

    def __init__(self, policy, task):
        """``task``: the knot env the policy drives (``knotenv.envs.knot.knot_task(env)`` behind any wrappers)."""
        self.policy, self.task = policy, task
        if self.task.action_mode != "delta":
            raise ValueError(f"DeltaFromAbsolute needs an env in delta mode, got {self.task.action_mode!r}")

    def reset(self) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        a_abs, state = self.policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        m = self.task.actions
        goal = from_action(m.actuators, np.clip(a_abs, -1.0, 1.0))
        return np.clip(m.sign * (goal - m.target) / m.max_step, -1.0, 1.0).astype(np.float32), state


__all__ = ["ActionMap", "DeltaFromAbsolute", "speed_field", "speeds"]
