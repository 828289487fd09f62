"""Typed dataclass configs: the single source of truth for every parameter of the knot env.

YAML files in ``configs/`` and ``key=value`` overrides only *override* these
defaults. Every numeric field carries its allowed range in its metadata, and
:func:`validate` refuses a bad value before any simulation, naming the field
and the range. Units are SI throughout (m, N, s, kg).

Each section's dataclass lives in a submodule (``scene``, ``weaver``, ``sim``,
``task``); import them from here. Fields whose doc says *crutch* are deliberate departures
from reality made for numerical stability; docs/explanation/numerical-crutches.md
explains each, and docs/reference/configuration.md lists every field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from knotenv.config.scene import FellConfig, WarpConfig, YarnConfig
from knotenv.config.sim import NOSLIP_PHASES, SimConfig
from knotenv.config.task import ACTION_MODES, ActionConfig, TaskConfig
from knotenv.config.weaver import WeaverConfig
from knotenv.configtree import (
    ConfigError,
    F,
    apply_overrides,
    check_tree,
    flatten,
    load_yaml,
    overrides_from,
    parse_kv,
    to_dict,
)

FIDELITIES = ("standard", "fast")


@dataclass
class KnotEnvConfig:
    warp: WarpConfig = field(default_factory=WarpConfig)
    yarn: YarnConfig = field(default_factory=YarnConfig)
    fell: FellConfig = field(default_factory=FellConfig)
    weaver: WeaverConfig = field(default_factory=WeaverConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    action: ActionConfig = field(default_factory=ActionConfig)


# "fast" fidelity: coarser warps, a 3.3x coarser step, the (graded, default) yarn on hinge pairs, and yarn–yarn
# contact kept (a knot whose yarn could pass through itself would not be a real knot). The knot must still verify.
# History (docs/model.md, "Fast fidelity"): at 16 yarn segments (1.9 mm chords) the knot held both pulls
# but never seated (0 % verified), at 18 it verified 9/20 at level 1, at 20 (0.2 ms) 85/100. With the
# step at 0.4 ms and the standard 24 segments it verified 92/100 at level 1 (standard: 96.5 %), 91/100 with
# the solver limits below, and runs 1.28x faster than the 20-segment 0.2 ms model (issue #12). At 0.4 ms with
# 20 segments: 81/100. Then noslip only for the pull and a 0.625 ms step: 99/100.
FAST_OVERRIDES: dict[str, Any] = {
    # (hinge-pair joints, the dense Jacobian and noslip only for the pull came from here and became both fidelities'
    # defaults in session 19. Hinge pairs: on 28 segments (60 yarn DoF instead of 75 on 24 ball joints) 1.20x less
    # CPU per sim-s, L1 98/100 (ball, 24: 99/100); on the 24 segments 1.43x but 93/100: a wrap bends too far per
    # joint for two hinges in series. Then 26 segments with solver tolerance 1e-5: 1.12x more, L1 98/100)
    # (the graded yarn, yarn.segments / yarn.tail_segments, is the default at both fidelities: on fast's hinge pairs
    # 1.34x less CPU per sim-s than 26 uniform segments and L1 100/100; uniform 20: 95/100, 18: 60/100)
    "sim.tolerance": 3e-5,  # (1e-5 until session 18: see below)
    # (the dense constraint Jacobian, MuJoCo's sparse from 60 DoF: the same equations, 1.21x less CPU per sim-s
    # at fast, interleaved, seeds 10000-10001, L1 198/200, sparse: 197/200)
    "warp.target_segments": 2,
    "warp.neighbour_segments": 1,
    # (session 18: tolerance 1e-5 -> 3e-5, target warps 3 -> 2 links, yarn.self_exclude 2 -> 3, together 1.08x less
    # CPU per sim-s (interleaved, seeds 10000-10001, both tie; alone 1.04x / 1.03x / 1.02x in session 17), L1 197/200
    # (198/200 before), L2 96/100 (93), L0 20/20, random delta actions 0/600 unstable; docs/speed-levers.md)
    "yarn.self_exclude": 3,
    # (noslip only for the pull test: 1.25x less CPU per sim-s at fast, L1 96/100, was 91/100; at standard on ball
    # joints it cost the knot 185/200 against 193/200 in session 11, on its hinge pairs none: docs/speed-levers.md)
    # with noslip off while the weaver holds the yarn, the step could grow: L1 at 0.4 / 0.5 / 0.625 / 1 ms:
    # 96 / 98 / 99 / 85 of 100 (24 ball-joint segments); 0.625 ms was 1.43x less CPU per sim-s than 0.4 ms. On the
    # 26 hinge-pair segments, 0.625 / 0.833 / 0.909 / 1 ms: 98 / 98 / 98 / 97 of 100, and 0.833 ms is 1.20x less CPU
    # per sim-s than 0.625 ms (0.909: 1.25x, 1 ms: 1.24x), soaking 0/200 unstable at levels 0-2 (docs/speed-levers.md)
    # (session 17, on the graded yarn and the dense Jacobian: 0.909 ms 1.09x less CPU per sim-s than 0.833 ms, L1
    # 198/200 as at 0.833 ms, L2 93/100 (94), L0 20/20, soak 0/600; 1 ms 1.19x but 96/100 with one unstable)
    # (session 21, on session 18's fast model: 1 ms 1.09x less CPU per sim-s than 0.909 ms, interleaved, seeds
    # 10000-10003, all tie; L1 198/200 (0.909 ms: 197/200), L2 96/100 (96/100), L0 20/20, soak 0/600 unstable)
    "sim.timestep": 1e-3,
    "sim.frame_skip": 10,  # the same 10 ms control period as standard (1/3000 s x 30)
    "weaver.coupling_solref": 2e-3,  # 2 x the step, MuJoCo's smallest (it clamps shorter time constants)
    # (the solver caps sim.iterations / sim.ls_iterations = 100 / 50, now both fidelities' defaults, came from
    # here: at 0.4 ms with 30 / 20, uniform random delta actions left 1, 3 and 5 of 200 episodes unstable at levels
    # 0-2; with 100 / 50 none)
}


def validate(cfg: KnotEnvConfig) -> KnotEnvConfig:
    """Check every field's range and the cross-field rules. Raises ConfigError."""
    check_tree(cfg)
    w, y = cfg.warp, cfg.yarn
    if w.pitch <= 2 * w.radius:
        raise ConfigError(
            f"warp.pitch={w.pitch} must exceed the warp diameter 2*warp.radius={2 * w.radius}; "
            f"allowed ({2 * w.radius}, 0.01]"
        )
    if w.z_top - w.z_bottom < 0.02:
        raise ConfigError(f"warp.z_top - warp.z_bottom must be >= 0.02 m, got {w.z_top - w.z_bottom}")
    if not (cfg.fell.z_top + cfg.weaver.knot_height < w.z_top - 0.01):
        raise ConfigError("weaver.knot_height must leave >= 10 mm of warp above the knot; lower it or raise warp.z_top")
    if y.tail_segments == 0 and y.length / y.segments < 1.5 * y.radius:
        raise ConfigError(
            f"yarn.segments={y.segments} too many for yarn.length={y.length}: segment length must be "
            f">= 1.5*yarn.radius; allowed [8, {int(y.length / (1.5 * y.radius))}]"
        )
    if y.tail_segments > 0:
        _check_graded_yarn(y)
    for name, imp in (
        ("sim.contact_solimp", cfg.sim.contact_solimp),
        ("fell.neighbour_knot_solimp", cfg.fell.neighbour_knot_solimp),
    ):
        if len(imp) != 5:
            raise ConfigError(f"{name} must have 5 numbers")
    return cfg


def _check_graded_yarn(y: YarnConfig) -> None:
    """A yarn with longer tail segments: at least 4 core segments, and no segment shorter than 1.5 * radius."""
    core = y.segments - 2 * y.tail_segments
    if core < 4:
        raise ConfigError(
            f"yarn.tail_segments={y.tail_segments} leaves {core} of yarn.segments={y.segments} for the core; "
            f"allowed [1, {(y.segments - 4) // 2}]"
        )
    if not y.core_length < y.length:
        raise ConfigError(f"yarn.core_length={y.core_length} must be shorter than yarn.length={y.length}")
    shortest = min(y.core_length / core, (y.length - y.core_length) / (2 * y.tail_segments))
    if shortest < 1.5 * y.radius:
        raise ConfigError(
            f"yarn.core_length={y.core_length} with yarn.segments={y.segments} and yarn.tail_segments="
            f"{y.tail_segments} gives a {shortest * 1e3:.2f} mm segment; each must be >= 1.5*yarn.radius "
            f"= {1.5 * y.radius * 1e3:.2f} mm"
        )


def make_config(config: str | Path | dict | KnotEnvConfig | None = None, fidelity: str = "standard") -> KnotEnvConfig:
    """Defaults, then fidelity overrides, then a YAML file path or a dict of overrides."""
    if fidelity not in FIDELITIES:
        raise ConfigError(f"fidelity={fidelity!r} is not allowed; choose one of {list(FIDELITIES)}")
    if isinstance(config, KnotEnvConfig):
        return validate(config)
    cfg = KnotEnvConfig()
    if fidelity == "fast":
        apply_overrides(cfg, FAST_OVERRIDES)
    overrides = overrides_from(config, "config (or a KnotEnvConfig)")
    env_part = overrides.get("env", overrides) if isinstance(overrides.get("env"), dict) else overrides
    apply_overrides(cfg, env_part)
    return validate(cfg)


__all__ = [
    "ACTION_MODES",
    "FIDELITIES",
    "NOSLIP_PHASES",
    "ActionConfig",
    "ConfigError",
    "F",
    "FellConfig",
    "KnotEnvConfig",
    "SimConfig",
    "TaskConfig",
    "WarpConfig",
    "WeaverConfig",
    "YarnConfig",
    "apply_overrides",
    "flatten",
    "load_yaml",
    "make_config",
    "parse_kv",
    "to_dict",
    "validate",
]
