"""The integrator, the constraint solver and the contact model (docs/explanation/numerical-crutches.md)."""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.configtree import F

NOSLIP_PHASES = ("always", "pull")


@dataclass
class SimConfig:
    """Integrator, solver and contact settings (see docs/numerical-crutches.md)."""

    timestep: float = F(
        1 / 3000,
        2e-5,
        2e-3,
        "crutch: physics timestep, s (docs/numerical-crutches.md); 0.25 ms until session 19, when 1/3000 s with "
        "the hinge pairs and noslip for the pull only kept the knot and the loom (docs/speed-levers.md)",
    )
    frame_skip: int = F(30, 1, 1000, "physics steps per env step (control period = timestep × frame_skip)")
    integrator: str = F("implicitfast", choices=("implicitfast", "implicit", "Euler", "RK4"))
    solver: str = F("Newton", choices=("Newton", "PGS", "CG"))
    cone: str = F("elliptic", choices=("elliptic", "pyramidal"))
    iterations: int = F(
        100,
        1,
        1000,
        "solver iterations (a cap: most steps exit on sim.tolerance long before it). Room for the hard steps of "
        "the coarser steps: with 30, the 0.25 ms standard step on graded yarn left 3 of 200 scripted L1 episodes "
        "unstable, each tied with 100; no cost (1.01x interleaved); fast at 0.4 ms: random actions unstable in "
        "1-5 of 200 episodes per level with 30 / 20, none with 100 / 50 (docs/speed-levers.md)",
    )
    ls_iterations: int = F(50, 1, 1000, "line-search iterations (a cap; 20 before session 14, see sim.iterations)")
    jacobian: str = F(
        "dense",
        choices=("auto", "dense", "sparse"),
        doc="speed lever (both fidelities: dense): constraint Jacobian layout (MuJoCo's opt.jacobian; auto = "
        "sparse from 60 DoF, so sparse here). The same equations in another memory layout, only the rounding "
        "differs: dense is 1.21x less CPU per sim-s at fast (its main island holds 72-78 of 84 DoF), 1.04x at "
        "standard on its ball joints (docs/speed-levers.md)",
    )
    tolerance: float = F(
        1e-8,
        1e-12,
        1e-2,
        "solver tolerance (early exit); speed lever (standard: off; fast: 1e-5, L1 98/100 with 26 hinge-pair "
        "segments, when it was taken): 1e-5 is L1 std 1.32x, fast 1.05x (docs/speed-levers.md)",
    )
    contact_solref: float = F(0.002, 1e-4, 0.1, "crutch: stiff contact time constant of every yarn contact geom, s")
    contact_solimp: tuple = F(
        (0.99, 0.9999, 1e-4, 0.5, 2.0), doc="crutch: stiff contact impedance of every yarn contact geom"
    )
    noslip_iterations: int = F(3, 0, 100, "crutch: noslip post-solver passes (removes soft-friction creep)")
    noslip_phase: str = F(
        "pull",
        choices=NOSLIP_PHASES,
        doc="crutch: when the noslip passes run: 'always', or 'pull' = only from when the env moves the weaver "
        "clear for the pull test (clearing, settling, both pulls), where the released knot must not creep; "
        "while the weaver holds the yarn, none (MuJoCo's soft friction). Noslip is 36-59 % of standard's mj_step "
        "(docs/speed-levers.md). 'always' was standard's until session 19: it judges a neighbour knot lying on "
        "the target warps more strictly (docs/loom.md), but loosens the hinge-pair knot",
    )
    impratio: float = F(
        1.0,
        1.0,
        1000.0,
        "crutch: ratio of frictional to normal contact impedance (elliptic cones): > 1 makes friction stiffer "
        "than the normal force, so less soft-friction creep, at no cost per step (MuJoCo's default 1)",
    )
    island: bool = F(
        True,
        doc="speed lever: solve constraint islands separately; False sets mjDSBL_ISLAND: one solve is cheaper "
        "here, the main island holds most DoF (L1 std 1.05x, fast 1.01x; docs/speed-levers.md)",
    )
    max_qacc: float = F(1e7, 1e2, 1e12, "|qacc| above this counts as unstable")
