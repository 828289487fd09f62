"""Typed config of the loom cycle (``knotenv/LoomCycle-v0``): mechanisms, pattern, reward.

Same rules as :mod:`knotenv.config`: the dataclasses are the source of truth,
``configs/loom.yaml`` and ``key=value`` overrides only override them, every
numeric field carries its allowed range, and :func:`validate_loom` refuses a bad
value naming the field and the range. SI units (m, N, s, kg, rad) except where
a field says degrees or revolutions.

Warp pitch and warp tension are *not* repeated here: the loom takes them from
the inner knot env's config (``warp.pitch``, ``warp.tension``; thesis: 15 N per
warp), so the knot and the loom always agree.

Mechanism speeds, forces and masses are design assumptions (the thesis gives the
mechanism types, not their drive data); they are chosen for a small desktop
loom and documented in ``docs/explanation/loom.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from knotenv.configtree import ConfigError, F, apply_overrides, check_tree, config_tree, overrides_from, section


@dataclass
class DriveLimits:
    """One servoed axis of a mechanism: the mass it moves and its position servo's motion limits.

    Each mechanism section holds its own (``weft.drive``, ``pile.box``, ...) with that axis's defaults; the
    speed and acceleration shape the trapezoidal velocity profile the servo follows.
    """

    mass: float = F(0.3, 0.005, 50.0, "mass the axis moves, kg")
    speed: float = F(0.4, 0.001, 5.0, "speed limit of the axis, m/s")
    accel: float = F(6.0, 0.01, 200.0, "acceleration limit of the axis, m/s²")
    tolerance: float = F(1e-3, 1e-6, 0.01, "the axis counts as at its goal within this, m")


@dataclass
class ForceDriveLimits(DriveLimits):
    """A servoed axis, as DriveLimits, with its own motor force limit (the heddle has a torque, the sley its beat)."""

    force: float = F(20.0, 0.1, 2000.0, "drive force limit, N")


@dataclass
class LoomFrameConfig:
    """The loom frame and the reduced warp model (thesis §6.1, App. A)."""

    warps: int = F(48, 4, 1600, "warps on the loom (thesis: 800 in 2 m); 2·knots + 2·selvedge_warps must fit")
    selvedge_warps: int = F(2, 0, 20, "warps at each side of the patch that are woven but carry no knots")
    beam_z: float = F(0.30, 0.05, 3.0, "height of the upper beam above the fell, m")
    heddle_z: float = F(0.15, 0.02, 2.0, "height of the heddle eyes above the fell, m")
    working_angle: float = F(86.0, 60.0, 89.9, "angle of each warp leg to the shed force at full shed, deg (App. A)")
    row_height: float = F(
        5e-3,
        0.0,
        0.05,
        "rise of the fell per woven row (its knots and wefts), m; 5 mm = square knots at 2.5 mm pitch (20 V x 20 H "
        "per dm; thesis §1.2 gives densities as V x H knots per dm²); 0 keeps the fell where the patch started",
    )


@dataclass
class HeddleConfig:
    """Rack and pinion: one pinion drives two racks (the platforms) in opposite directions (§6.2.1)."""

    pinion_radius: float = F(0.02, 0.002, 0.2, "pinion pitch radius, m")
    pinion_inertia: float = F(2e-4, 1e-7, 1.0, "pinion + gearbox + motor inertia at the pinion, kg·m²")
    torque: float = F(5.0, 0.01, 1000.0, "pinion torque limit after the gearbox, N·m")
    drive: DriveLimits = section(
        lambda: DriveLimits(mass=0.4, speed=0.12, accel=3.0, tolerance=2e-4),
        "the platforms' motion at the racks (mass: each platform's); the shed counts as reached within its tolerance",
    )


@dataclass
class WeftConfig:
    """Mobile robot with conical wheels riding on the warps, carrying the weft holder (§6.2.2, Fig. 6.27)."""

    drive: ForceDriveLimits = section(
        lambda: ForceDriveLimits(mass=0.25, speed=0.5, accel=6.0, force=20.0, tolerance=1e-3),
        "the carrier's drive; the carrier counts as parked within its tolerance",
    )
    rolling_resistance: float = F(0.02, 0.0, 0.5, "rolling resistance coefficient of the wheels on the warps")
    footprint_warps: int = F(8, 1, 200, "warps under the carrier's wheels at a time (each pressed with App. A's load)")
    park_margin: float = F(0.02, 0.002, 0.5, "where the carrier waits, beyond the outermost warp, m")
    insertion_z: float = F(0.03, 0.005, 0.5, "height above the fell where the weft is laid in the shed, m")
    wheel_radius: float = F(6e-3, 1e-3, 0.05, "conical wheel radius at its large end, m (geometry for show)")


@dataclass
class SleyConfig:
    """Prismatic actuator plus four-bar beating the weft onto the fell (§6.2.2, Fig. 6.12b–6.13).

    The four-bar is reduced to its output: a swing hinge that brings the comb into
    the warp sheet, then the prismatic actuator presses it down.
    """

    drive: DriveLimits = section(
        lambda: DriveLimits(mass=0.3, speed=0.4, accel=8.0, tolerance=2e-4),
        "the press (mass: comb + slide); its force limit is the beat-up force (the knot env's "
        "weft.beat_force_per_width over the patch), and the weft counts as at the fell within its tolerance",
    )
    overtravel: float = F(1e-3, 0.0, 0.01, "the press target lies this far below the weft at the fell, m")
    swing_angle: float = F(0.6, 0.05, 1.5, "four-bar output rotation from parked to in the warp sheet, rad")
    swing_speed: float = F(8.0, 0.1, 100.0, "swing speed limit, rad/s")
    swing_accel: float = F(150.0, 1.0, 5000.0, "swing acceleration limit, rad/s²")
    weft_radius: float = F(0.4e-3, 0.1e-3, 3e-3, "radius of the beaten weft (both picks of a row together), m")
    weft_friction: float = F(0.3, 0.0, 2.0, "friction of the weft on each warp it crosses while beaten down")
    weft_mass: float = F(
        0.02, 1e-4, 1.0, "crutch: mass of the beaten weft line, kg (heavier than real for stiff contact)"
    )


@dataclass
class PilePrepConfig:
    """Colour tubes on a stepper-driven selection box, Geneva-indexed handler, knife (§6.2.4, Fig. 6.17)."""

    tube_pitch: float = F(0.012, 0.002, 0.1, "spacing of the colour tubes in the selection box, m")
    box: ForceDriveLimits = section(
        lambda: ForceDriveLimits(mass=0.15, speed=0.3, accel=8.0, force=15.0, tolerance=2e-4),
        "the selection box's stepper drive (mass: the box with its tubes); a tube counts as aligned within its "
        "tolerance",
    )
    handlings: int = F(4, 3, 12, "pile handlings on the handler = Geneva wheel slots (one index = 2π/handlings)")
    indexes_per_knot: int = F(2, 1, 11, "Geneva indexes per knot: draw the pile past the knife, then present it")
    driver_speed: float = F(10.0, 0.1, 100.0, "Geneva driver speed limit, rev/s")
    driver_accel: float = F(400.0, 1.0, 1e5, "Geneva driver acceleration limit, rev/s²")
    driver_torque: float = F(2.0, 0.001, 100.0, "Geneva driver torque limit, N·m")
    wheel_inertia: float = F(1e-5, 1e-8, 1e-2, "Geneva wheel + pile handler inertia, kg·m²")
    angle_tolerance: float = F(0.01, 1e-5, 0.2, "the wheel counts as indexed within this of its station, rad")
    knife_stroke: float = F(6e-3, 5e-4, 0.05, "knife travel between its end stops (open, closed over the tube), m")
    knife_mass: float = F(0.02, 1e-3, 1.0, "knife mass, kg")
    knife_force: float = F(20.0, 0.1, 500.0, "knife cylinder force (it drives the knife onto its end stop), N")
    knife_speed: float = F(
        0.3, 0.005, 5.0, "knife speed with the full force and no load (sets the cylinder's damping), m/s"
    )
    cut_force: float = F(3.0, 0.0, 200.0, "resistance of the pile while cut, N (acts as sliding friction)")
    knife_tolerance: float = F(2e-4, 1e-6, 5e-3, "the knife counts as on its end stop within this, m")


@dataclass
class ArmConfig:
    """PPP arm carrying the weaver between warp pairs (§6.2.3); simulated, not computed."""

    drive: ForceDriveLimits = section(
        lambda: ForceDriveLimits(mass=1.5, speed=0.25, accel=5.0, force=60.0, tolerance=1e-4),
        "each of the x and z axes (mass: the arm carriage with the weaver); the arm counts as arrived within its "
        "tolerance",
    )
    lift: float = F(4e-3, 0.0, 0.05, "the weaver lifts this far before travelling to the next pair, m")


@dataclass
class CutterConfig:
    """Pile cutter (shearing blade carriage) crossing the patch every few rows (thesis §1.2)."""

    every_rows: int = F(
        2, 1, 100, "cut the pile after every this many rows (thesis: each two rows); also after the last"
    )
    drive: ForceDriveLimits = section(
        lambda: ForceDriveLimits(mass=0.3, speed=0.4, accel=6.0, force=20.0, tolerance=1e-3),
        "the blade carriage's drive; the cutter counts as parked within its tolerance",
    )
    cut_force_per_knot: float = F(0.5, 0.0, 100.0, "shearing resistance per knot in a row, N")


@dataclass
class PatternConfig:
    """The carpet pattern: colours available and how a built-in motif is fitted to the patch."""

    palette_size: int = F(6, 1, 32, "colour tubes in the pile preparation (max colours in one pattern)")
    fit: str = F(
        "sample", doc="how a built-in motif becomes R×K: nearest-neighbour sample or tile", choices=("sample", "tile")
    )


@dataclass
class LoomRewardConfig:
    """Named reward terms; each weighted term is in ``info["reward_terms"]`` and they sum to the reward."""

    w_knot: float = F(1.0, 0.0, 100.0, "weight on the knot env's own reward, every step of a knot")
    w_pattern: float = F(10.0, 0.0, 1000.0, "bonus when a knot completes verified, holding and in the target colour")
    w_miss: float = F(5.0, 0.0, 1000.0, "penalty when a knot completes otherwise")


@dataclass
class LoomSimConfig:
    """The mechanism model's step and servos, and what the loom cycle counts and keeps between knots."""

    timestep: float = F(5e-4, 1e-5, 5e-3, "mechanism model timestep, s")
    servo_hz: float = F(25.0, 1.0, 200.0, "bandwidth of every mechanism position servo, Hz (gains from the inertia)")
    coupling_hz: float = F(60.0, 1.0, 400.0, "bandwidth of the Geneva pin–slot coupling servo, Hz")
    settle_rate: float = F(20.0, 0.1, 1e4, "a joint has settled when |velocity| < tolerance × this (1/s)")
    phase_timeout: float = F(5.0, 0.1, 120.0, "a phase that has not reached its goal after this is a fault, s")
    count_pull_test: bool = F(
        False, doc="count the knot env's pull test (a verification, not a loom motion) in loom time"
    )
    overlap_pile_prep: bool = F(
        True,
        doc="prepare the next knot's pile while the current knot is tied (after its grasp, the handler is free); "
        "False: one after the other",
    )
    neighbour_knots: bool = F(
        True,
        doc="knots stay on the warps: each knot after the first of a row is tied beside the previous verified "
        "knot, left in its final shape as static yarn (fell.neighbour_knot; docs/explanation/loom.md); False: "
        "every knot alone",
    )


@dataclass
class FaultConfig:
    """Injected mechanism faults, each drawn per event from the loom env's seeded RNG (same seed, same faults).

    What the controller sees decides the effect (docs/explanation/loom.md, "The colour is physical"):

    * a Geneva slip is *not* detected (the controller counts driver turns, the wheel has no encoder): the
      handler ends one handling further, so the weaver is presented an empty handling (no pile: a failed
      cell) or, after several slips, a stale pile of another colour (a wrong-colour cell); the rate is per
      index (``pile.indexes_per_knot`` per knot), so a knot is hit with 1 − (1 − p)^indexes_per_knot;
    * a broken weft is detected by the weft stop motion, which halts the loom: the episode is truncated;
    * a knife that jams short of its closed stop is detected by the stop's sensor: it opens and cuts again
      (a retry, costing time), and after ``knife_retries`` failed retries the loom halts (truncation).
    """

    geneva_slip: float = F(0.0, 0.0, 1.0, "probability that a Geneva index slips one slot further (undetected)")
    weft_break: float = F(0.0, 0.0, 1.0, "probability per weft pass that the weft breaks (loom halts: truncation)")
    knife_fail: float = F(0.0, 0.0, 1.0, "probability per cut that the knife jams short of its stop (retried)")
    knife_jam_depth: float = F(0.5, 0.05, 0.95, "a jammed blade is stopped at this fraction of pile.knife_stroke")
    knife_detect_time: float = F(
        0.05, 0.005, 5.0, "the controller calls a cut failed when the closed-stop sensor is not made after this, s"
    )
    knife_retries: int = F(3, 0, 20, "cuts retried after a knife failure before the loom halts")


@config_tree
class LoomConfig:
    """The loom cycle's config tree: one section per mechanism, then the pattern, reward, model and faults."""

    loom: LoomFrameConfig
    heddle: HeddleConfig
    weft: WeftConfig
    sley: SleyConfig
    pile: PilePrepConfig
    arm: ArmConfig
    cutter: CutterConfig
    pattern: PatternConfig
    reward: LoomRewardConfig
    sim: LoomSimConfig
    faults: FaultConfig


def validate_loom(cfg: LoomConfig) -> LoomConfig:
    """Check every field's range and the cross-field rules. Raises ConfigError."""
    check_tree(cfg)
    lf = cfg.loom
    if lf.heddle_z >= lf.beam_z:
        raise ConfigError(f"loom.heddle_z={lf.heddle_z} must lie below loom.beam_z={lf.beam_z}")
    if cfg.weft.insertion_z >= lf.heddle_z:
        raise ConfigError(f"weft.insertion_z={cfg.weft.insertion_z} must lie below loom.heddle_z={lf.heddle_z}")
    if 2 * lf.selvedge_warps + 2 > lf.warps:
        raise ConfigError(
            f"loom.warps={lf.warps} leaves no room for one knot beside 2×loom.selvedge_warps={lf.selvedge_warps}; "
            f"allowed loom.selvedge_warps <= {(lf.warps - 2) // 2}"
        )
    if cfg.pile.cut_force >= cfg.pile.knife_force:
        raise ConfigError(
            f"pile.cut_force={cfg.pile.cut_force} must be below pile.knife_force={cfg.pile.knife_force} "
            "(the knife could not cut)"
        )
    if cfg.pile.indexes_per_knot >= cfg.pile.handlings:
        raise ConfigError(
            f"pile.indexes_per_knot={cfg.pile.indexes_per_knot} must be below pile.handlings={cfg.pile.handlings}"
        )
    return cfg


def make_loom_config(config: str | Path | dict | LoomConfig | None = None) -> LoomConfig:
    """Defaults, then a YAML file path or a dict of dotted overrides (``{"heddle.drive.speed": 0.2}``)."""
    if isinstance(config, LoomConfig):
        return validate_loom(config)
    cfg = LoomConfig()
    overrides = overrides_from(config, "loom_config (or a LoomConfig)")
    apply_overrides(cfg, overrides)
    return validate_loom(cfg)


__all__ = [
    "ArmConfig",
    "CutterConfig",
    "DriveLimits",
    "FaultConfig",
    "ForceDriveLimits",
    "HeddleConfig",
    "LoomConfig",
    "LoomFrameConfig",
    "LoomRewardConfig",
    "LoomSimConfig",
    "PatternConfig",
    "PilePrepConfig",
    "SleyConfig",
    "WeftConfig",
    "make_loom_config",
    "validate_loom",
]
