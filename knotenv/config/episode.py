"""Where an episode starts (the standard reset or a stored demonstration state) and level 3's disturbances."""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.configtree import ConfigError, F
from knotenv.knots.stages import all_stage_names

START_MODES = ("reset", "demo")
UNIFORM = "uniform"  # start.stage: a step drawn uniformly from the stored demonstration steps


def _start_stage(path: str, value):
    allowed = (UNIFORM, *all_stage_names())
    if value not in allowed:
        raise ConfigError(f"{path}={value!r} is not allowed; choose one of {list(allowed)}")
    return value


@dataclass
class StartConfig:
    """The episode's start state (knotenv.envs.demo_start). Evaluation always uses the standard reset: the
    harness builds its envs with ``start.mode='reset'`` and passes no reset options."""

    mode: str = F(
        "reset",
        choices=START_MODES,
        doc="'reset': the presented pile (the standard reset); 'demo': a stored state of a scripted demonstration "
        "from the demo bank start.demos, for RL from demonstration states (Salimans & Chen 2018; RFCL 2024)",
    )
    stage: str = F(
        UNIFORM,
        check=_start_stage,
        doc="start.mode 'demo': start where a demonstration begins this ladder stage (its first step with the "
        "stages before it reached), or 'uniform': a uniformly drawn stored step",
    )
    demos: str = F("", doc="start.mode 'demo': path of the demo bank (.npz, knotenv.envs.demo_start)")


@dataclass
class DisturbConfig:
    """Randomization level 3's disturbances, on top of level 2's tolerances (knotenv.envs.disturb). Off at 0-2.

    The values are design assumptions sized from what a knotting cell would see, and from the scripted knot's
    measured sensitivity (issue #41: 20/20 with 0.2 mm keypoint noise, 7/20 with 1 mm at level 1, 15/20 with
    0.5 mm and 20 ms of delay at level 2).
    """

    keypoint_noise: float = F(
        0.7e-3,
        0.0,
        5e-3,
        "level 3: σ of the zero-mean Gaussian noise added to every yarn and warp keypoint coordinate of the "
        "observation, each step, m. A vision tracker on a 1 mm yarn: a close-up camera at ~0.1 mm per pixel and a "
        "keypoint error of 5-10 px gives 0.5-1 mm (issue #41); 0.7 mm lies inside that band",
    )
    delay_steps: int = F(
        2,
        0,
        20,
        "level 3: actuator delay, env steps (10 ms each): the drives receive the targets of this many steps "
        "earlier. 2 = 20 ms, about a servo network's command-to-motion latency at a 100 Hz command rate",
    )
    slip_prob: float = F(
        0.2,
        0.0,
        1.0,
        "level 3: probability that a closing grasp (a knotting finger or the pile-end gripper) catches the yarn "
        "slipped, i.e. holds it slip_distance further in from the end than where it closed; drawn per grasp",
    )
    slip_distance: float = F(
        1e-3,
        0.0,
        5e-3,
        "level 3: how far along the yarn a slipped grasp holds it from the intended point, m (one yarn diameter: "
        "the wool slides through the jaw before the jaw's grip force builds up)",
    )


@dataclass
class CurriculumConfig:
    """The reverse curriculum's schedule (knotenv.envs.curriculum.ReverseCurriculum; a training section, not the
    env's). RFCL (ICLR 2024) moves a demonstration's start back once it succeeds in most of a few episodes."""

    threshold: float = F(0.8, 0.01, 1.0, "success rate over the window from one start that moves that start back")
    window: int = F(10, 1, 10000, "episodes from one start that its success rate is taken over")
    step_size: int = F(10, 1, 10000, "env steps (10 ms each) a start moves back towards the demonstration's reset")
    start_back: int = F(10, 0, 100000, "each demonstration's first start: this many steps before its last stored step")
    pick: str = F(
        "balanced",
        choices=("balanced", "uniform"),
        doc="which demonstration an episode starts from: the one with the fewest episodes, or drawn uniformly",
    )


__all__ = ["START_MODES", "UNIFORM", "CurriculumConfig", "DisturbConfig", "StartConfig"]
