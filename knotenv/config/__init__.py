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

from pathlib import Path
from typing import Any

from knotenv.config.episode import DisturbConfig, StartConfig
from knotenv.config.scene import FellConfig, WarpConfig, YarnConfig
from knotenv.config.sim import NOSLIP_PHASES, ContactConfig, SimConfig
from knotenv.config.task import ACTION_MODES, ActionConfig, TaskConfig
from knotenv.config.weaver import WeaverConfig
from knotenv.config.weft import WeftConfig
from knotenv.configtree import (
    ConfigError,
    F,
    apply_overrides,
    check_tree,
    config_tree,
    flatten,
    load_yaml,
    overrides_from,
    parse_kv,
    to_dict,
)

FIDELITIES = ("standard", "fast")


@config_tree
class KnotEnvConfig:
    """The knot env's config tree: one section per part of the scene, the simulation and the task."""

    warp: WarpConfig
    yarn: YarnConfig
    fell: FellConfig
    weaver: WeaverConfig
    sim: SimConfig
    task: TaskConfig
    action: ActionConfig
    weft: WeftConfig
    start: StartConfig
    disturb: DisturbConfig


# The "fast" fidelity, the one policies train on: the same knot, scene and task on a coarser, cheaper model. Its
# scripted knot must still verify at standard's rate; docs/explanation/speed-levers.md gives each override's
# evidence. Yarn–yarn contact stays on (a yarn that passes through itself ties no real knot).
FAST_OVERRIDES: dict[str, Any] = {
    # a 3x longer physics step; the noslip passes for the pull only (sim.noslip_phase) are what let it grow
    "sim.timestep": 1e-3,
    # the same 10 ms control period as standard (1/3000 s x 30)
    "sim.frame_skip": 10,
    # 2 x the step, the stiffest coupling MuJoCo allows (it clamps shorter time constants to 2 x timestep)
    "weaver.coupling_solref": 2e-3,
    # an earlier solver exit (standard: 1e-8); the fast knot verifies as often as with 1e-8
    "sim.tolerance": 3e-5,
    # fewer warp links, fewer DoF in the solve; the knot still verifies on two links per target warp
    "warp.target_segments": 2,
    "warp.neighbour_segments": 1,
    # one more excluded neighbour per yarn segment: fewer contact pairs; a hairpin tighter than ~1 mm could fold
    "yarn.self_exclude": 3,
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
    "ContactConfig",
    "F",
    "FellConfig",
    "KnotEnvConfig",
    "SimConfig",
    "TaskConfig",
    "WarpConfig",
    "WeaverConfig",
    "WeftConfig",
    "YarnConfig",
    "apply_overrides",
    "flatten",
    "load_yaml",
    "make_config",
    "parse_kv",
    "to_dict",
    "validate",
]
