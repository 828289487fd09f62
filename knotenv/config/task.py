"""The task (knot, reward, termination, pull test) and how an action becomes actuator targets."""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.configtree import ConfigError, F
from knotenv.knots import catalog
from knotenv.knots.stages import all_stage_names


def _catalogued_knot(path: str, value):
    if value not in catalog.names():
        raise ConfigError(f"{path}={value!r} is not allowed; choose one of {catalog.names()}")
    return value


REWARD_MODES = ("dense", "staged", "sparse")
HOLD_TEST_CHOICES = ("catalog", *catalog.HOLD_TESTS, "both")  # task.hold_test


def _known_stage(path: str, value):
    if value not in all_stage_names():
        raise ConfigError(f"{path}={value!r} is not allowed; choose one of {list(all_stage_names())}")
    return value


@dataclass
class TaskConfig:
    """Observation, reward, termination and the pull test."""

    target: str = F("symmetric", check=_catalogued_knot, doc="the knot to tie: a name in knotenv.knots.catalog")
    time_limit: float = F(
        4.0,
        0.5,
        60.0,
        "episode truncation, s of simulated time: the scripted knot ties and passes its pull test in about 3.4 s",
    )
    pull_force: float = F(
        0.2,
        0.0,
        5.0,
        "pull test: force on each tail, N, first −y (tightens a Ghiordes knot), then +z (strips a knot that is only "
        "trapped)",
    )
    pull_duration: float = F(0.5, 0.05, 5.0, "pull test: hold time of each of the two pulls after its ramp, s")
    pull_ramp: float = F(
        0.05, 0.001, 1.0, "pull test: time over which each pull force ramps up, s: a step load would shake the knot"
    )
    pull_max_creep: float = F(
        2e-3,
        1e-5,
        0.1,
        "pull test: largest knot speed at the end of each pull, m/s: a holding knot stands still; noslip leaves under "
        "0.5 mm/s",
    )
    clear_lift: float = F(5e-3, -0.02, 0.02, "before the pull the env lifts the weaver's arm to this arm_z, m")
    clear_time: float = F(
        0.2, 0.02, 2.0, "time the env gives the weaver to move clear and the knot to settle before the pull, s"
    )
    seat_tolerance: float = F(2e-3, 1e-4, 0.02, "pull test: largest knot displacement over both pulls, m")
    hold_test: str = F(
        "catalog",
        choices=HOLD_TEST_CHOICES,
        doc="which hold test judges the knot: 'catalog' the one its catalog entry names (symmetric: bare, "
        "asymmetric: woven), 'bare' the pulls alone, 'woven' the next weft beaten over the knot first, 'both' "
        "runs both (the catalog's decides success; info['hold_tests'] has each; knotenv/knots/hold_tests.py)",
    )
    max_gap: float = F(3e-4, 0.0, 5e-3, "a verified knot is tight: largest yarn–warp gap at its crossings, m")
    knot_check_every: int = F(
        16,
        1,
        50,
        "speed lever: while a grasp or the pile handler holds the yarn, the full knot check (class, word, tails, "
        "height, gap: reward potential and info) runs every this many env steps, the wraps every step; once the yarn "
        "is free, every step. Observations, actions and terminations do not change; the reward's potential lags at "
        "most k − 1 steps (1: every step)",
    )
    seated_height: float = F(
        4e-3, 5e-4, 0.02, "the knot counts as seated within this height above the fell, m: about three yarn diameters"
    )
    yarn_keypoints: int = F(9, 3, 96, "yarn centre-line keypoints in the observation")
    warp_keypoints: int = F(5, 2, 40, "keypoints per target warp in the observation")
    w_progress: float = F(1.0, 0.0, 100.0, "reward weight: change in winding progress")
    w_success: float = F(10.0, 0.0, 1000.0, "reward weight: verified knot that holds")
    w_seated: float = F(0.5, 0.0, 100.0, "reward weight: knot pushed down onto the fell")
    w_tension: float = F(0.5, 0.0, 100.0, "reward weight: penalty for warp over-tension")
    w_action: float = F(0.01, 0.0, 10.0, "reward weight: action magnitude penalty")
    w_failure: float = F(5.0, 0.0, 1000.0, "reward weight: penalty for unrecoverable failure")
    learning_obs: bool = F(
        False, doc="append ctrl_target, ends_to_grippers and ends_to_gap to the observation (for learned policies)"
    )
    goal_stage: str = F(
        "holds",
        check=_known_stage,
        doc="the stage of the task ladder (knotenv.knots.stages) whose predicate ends the episode with success; "
        "'holds' (the last stage of every knot): the verified knot",
    )
    reward_mode: str = F(
        "dense",
        choices=REWARD_MODES,
        doc="'dense': progress, success, tension, action and failure terms; 'staged': w_stage per ladder stage "
        "first reached instead of progress; 'sparse': the success term alone (knotenv.envs.rewards)",
    )
    w_stage: float = F(1.0, 0.0, 1000.0, "reward weight (reward_mode 'staged'): bonus per ladder stage first reached")


ACTION_MODES = ("absolute", "delta")


@dataclass
class ActionConfig:
    """How an action becomes actuator targets (:mod:`knotenv.envs.actions`).

    ``absolute``: the action is the target over each actuator's range (the scripted plans and the residual).
    ``delta``: each step moves each target by at most ``action × speed × control period``, from the home
    targets at reset, clipped to the range; an exploring policy then cannot throw a drive across its range.
    The thesis gives no drive speeds (Ch. 6): the speeds are design assumptions, each about the fastest
    target speed the scripted symmetric and asymmetric plans use, so delta mode can replay them
    (docs/explanation/action-modes.md).
    """

    mode: str = F("absolute", choices=ACTION_MODES, doc="absolute targets or rate-limited target steps")
    slew_limit: bool = F(False, doc="absolute mode: targets move to the commanded ones at most at the speeds below")
    arm_speed: float = F(0.12, 1e-4, 2.0, "PPP arm stages arm_x/y/z, m/s (scripted plan: up to 0.114 at level 2)")
    spreader_speed: float = F(0.1, 1e-4, 2.0, "spreader_reach and spreader_open, m/s (scripted: 0.1)")
    finger_speed: float = F(0.06, 1e-4, 2.0, "finger slides, m/s (scripted: 0.053)")
    finger_rot_speed: float = F(8.0, 0.01, 100.0, "finger rotations, rad/s (scripted: <= 7.0 at level 2)")
    pile_speed: float = F(0.14, 1e-4, 2.0, "pile_reach, m/s (scripted: up to 0.126 at level 2)")
    grip_speed: float = F(0.02, 1e-4, 1.0, "finger_grip and pile_grip jaws, m/s (scripted: 0.02)")
