"""The integrator, the constraint solver and the contact model (docs/explanation/numerical-crutches.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from knotenv.configtree import ConfigError, F, section

NOSLIP_PHASES = ("always", "pull")


def _check_solimp(path: str, value) -> tuple:
    ok = isinstance(value, (list, tuple)) and len(value) == 5
    if not ok or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise ConfigError(f"{path}={value!r} must be 5 finite numbers (dmin, dmax, width, midpoint, power)")
    return tuple(value)


@dataclass
class ContactConfig:
    """A contact's softness: MuJoCo's solref (time constant, damping ratio 1) and solimp (impedance)."""

    solref: float = F(0.002, 1e-4, 0.1, "contact time constant, s: how fast a penetration is pushed out")
    solimp: tuple = F(
        (0.99, 0.9999, 1e-4, 0.5, 2.0),
        doc="contact impedance (dmin, dmax, width in m, midpoint, power): how stiff the contact is over its width",
        check=_check_solimp,
    )

    def mujoco(self) -> tuple[list[float], list[float]]:
        """The geom's ``solref`` and ``solimp``."""
        return [self.solref, 1.0], list(self.solimp)


@dataclass
class SimConfig:
    """Integrator, solver and contact settings (see docs/explanation/numerical-crutches.md)."""

    timestep: float = F(
        1 / 3000,
        2e-5,
        2e-3,
        "crutch: physics timestep, s: the largest at which the scripted knot and the loom's knots still verify at "
        "their rates",
    )
    frame_skip: int = F(
        30, 1, 1000, "physics steps per env step; control period = sim.timestep × frame_skip = 10 ms at both fidelities"
    )
    integrator: str = F(
        "implicitfast",
        choices=("implicitfast", "implicit", "Euler", "RK4"),
        doc="MuJoCo integrator: implicitfast integrates the damping crutches implicitly at the cost of an explicit "
        "step",
    )
    solver: str = F(
        "Newton",
        choices=("Newton", "PGS", "CG"),
        doc="MuJoCo constraint solver: Newton converges on the stiff knot contacts; CG blew up",
    )
    cone: str = F(
        "elliptic",
        choices=("elliptic", "pyramidal"),
        doc="friction cone: elliptic is exact Coulomb friction; on pyramidal cones the knot slides in the pull",
    )
    iterations: int = F(
        100,
        1,
        1000,
        "cap on the solver's iterations: most steps exit on sim.tolerance long before it; the hardest steps of random "
        "actions need the room",
    )
    ls_iterations: int = F(
        50, 1, 1000, "cap on the line-search iterations of each solver iteration (see sim.iterations)"
    )
    jacobian: str = F(
        "dense",
        choices=("auto", "dense", "sparse"),
        doc="speed lever: constraint Jacobian layout (MuJoCo's opt.jacobian; auto = sparse from 60 DoF). The same "
        "equations: dense is faster here, where the main island holds most DoF",
    )
    tolerance: float = F(
        1e-8,
        1e-12,
        1e-2,
        "speed lever: solver tolerance for the early exit; standard 1e-8 (as good as exact), fast 3e-5, where the "
        "knot still verifies at standard's rate",
    )
    contact: ContactConfig = section(
        ContactConfig,
        doc="crutch: the softness of every yarn contact geom: a 2 ms time constant, stiff from 0.1 mm of penetration, "
        "so the 1 mm yarn cannot pass through the 1 mm warps (MuJoCo's default lets it)",
    )
    noslip_iterations: int = F(
        3,
        0,
        100,
        "crutch: noslip post-solver passes: they remove the creep of soft friction (about 2 mm/s, over the pull "
        "test's limit); 1 costs as much as 3",
    )
    noslip_phase: str = F(
        "pull",
        choices=NOSLIP_PHASES,
        doc="crutch: when the noslip passes run: 'always', or 'pull' = from when the env moves the weaver clear for "
        "the pull test, where the released knot must not creep. While the weaver holds the yarn its servos carry "
        "the loads, and exact friction there loosens the hinge-pair knot",
    )
    impratio: float = F(
        1.0,
        1.0,
        1000.0,
        "crutch: ratio of frictional to normal contact impedance (elliptic cones): > 1 stiffens friction against "
        "creep at no cost per step; MuJoCo's default 1, since higher values went unstable on these stiff contacts "
        "without noslip",
    )
    island: bool = F(
        True,
        doc="speed lever: solve constraint islands separately (False sets mjDSBL_ISLAND); on, since off gains little "
        "here and made a posed knot unstable",
    )
    max_qacc: float = F(
        1e7,
        1e2,
        1e12,
        "an |qacc| above this ends the episode as unstable (info['unstable']): far above any acceleration the real "
        "scene sees",
    )
