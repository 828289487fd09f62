"""The scene's materials and geometry: the warps, the pile yarn and the fell (thesis §6.1, App. A)."""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.configtree import F


@dataclass
class WarpConfig:
    """The loom window: target warp pair plus neighbours (thesis §6.1, App. A)."""

    n_neighbours: int = F(2, 0, 4, "neighbour warps on each side of the target pair")
    pitch: float = F(2.5e-3, 0.63e-3, 10e-3, "warp centre spacing; 800 warps in 2 m (thesis)")
    radius: float = F(0.5e-3, 0.1e-3, 2e-3, "warp radius (cotton, ~1 mm diameter)")
    tension: float = F(15.0, 0.1, 100.0, "warp tension per warp (thesis: ~15 N)")
    break_tension: float = F(60.0, 1.0, 500.0, "tension at which the episode fails (warp break)")
    z_bottom: float = F(-0.01, -0.1, 0.0, "lower end of the simulated warp window (inside the fell)")
    z_top: float = F(0.05, 0.01, 0.3, "upper end of the simulated warp window")
    target_segments: int = F(6, 2, 40, "capsule links per target warp")
    neighbour_segments: int = F(2, 1, 40, "capsule links per neighbour warp")
    neighbour_model: str = F(
        "chain",
        choices=("chain", "static"),
        doc="speed lever: 'static' makes each neighbour warp one rigid capsule fixed to the loom (no DoF, no pin; "
        "its tension reads as warp.tension); 'chain' tensioned links like the targets (docs/speed-levers.md)",
    )
    linear_density: float = F(1e-3, 1e-5, 1e-1, "mass per length, kg/m (before mass_scale)")
    mass_scale: float = F(100.0, 1.0, 1e4, "crutch: warp link mass multiplier for stability")
    joint_damping: float = F(2e-4, 0.0, 1.0, "crutch: damping on warp link joints, N·m·s/rad")
    armature: float = F(1e-8, 0.0, 1e-3, "crutch: rotor inertia on warp joints, kg·m²")
    friction: float = F(
        0.45, 0.0, 2.0, "yarn–warp sliding friction (wool on cotton 0.3–0.6, docs/model.md); wins by contact priority"
    )


@dataclass
class YarnConfig:
    """The cut pile yarn (wool) as presented by the pile preparation system (Fig. 6.17)."""

    length: float = F(0.030, 0.015, 0.06, "cut pile length (literature: 25–35 mm per knot)")
    radius: float = F(0.5e-3, 0.1e-3, 1.5e-3, "yarn radius (~1 mm diameter wool)")
    segments: int = F(
        20, 8, 96, "capsule segments along the yarn (graded with yarn.tail_segments: 16 x 1.25 mm core chords)"
    )
    bending_stiffness: float = F(1e-8, 1e-10, 1e-4, "EI, N·m² (wool yarn: 0.1–1 cN·mm² = 1e-9–1e-8)")
    density: float = F(650.0, 50.0, 3000.0, "bulk density of the yarn, kg/m³ (wool fibre 1310, packing ~0.5)")
    mass_scale: float = F(300.0, 1.0, 1e5, "crutch: yarn mass multiplier, gravity-compensated")
    damping: float = F(2e-6, 0.0, 1e-2, "crutch: joint damping between segments, N·m·s/rad")
    armature: float = F(1e-10, 0.0, 1e-6, "crutch: rotor inertia on the yarn joints, kg·m² (calms squeezes)")
    friction: float = F(0.45, 0.05, 2.0, "yarn–yarn sliding friction (wool on wool, docs/model.md)")
    self_collision: bool = F(True, doc="yarn–yarn contact (segments > self_exclude apart)")
    self_exclude: int = F(2, 1, 8, "neighbouring segments within this index distance never collide")
    tail_segments: int = F(
        2,
        0,
        16,
        "speed lever (both fidelities: 2): segments on each free tail, the yarn beyond the middle "
        "yarn.core_length, which are longer than the core's (0: every segment the same length, yarn.length / "
        "yarn.segments). The wraps lie within about +-8.3 mm of the yarn's middle at level 2, so only the core "
        "needs the short chords a tight wrap does; with 20 segments, 16 x 1.25 mm in the core, the uniform 24's "
        "chord (docs/speed-levers.md)",
    )
    core_length: float = F(
        0.02,
        0.005,
        0.06,
        "with yarn.tail_segments > 0: length of the middle stretch of the yarn, split evenly into yarn.segments - "
        "2 * yarn.tail_segments segments; each tail, (yarn.length - core_length) / 2, into yarn.tail_segments, m",
    )
    joint_type: str = F(
        "hinge_pair",
        choices=("ball", "hinge_pair"),
        doc="speed lever (both fidelities since session 19): 'hinge_pair' joins segments by two bending hinges (no "
        "twist DoF, 1 DoF fewer per joint) instead of a ball joint. At standard with noslip always on it loosened "
        "the knot (L1 177/200, 1.41x); with noslip only for the pull (sim.noslip_phase) the knot stays tight "
        "(docs/speed-levers.md, session 19). At fast on 24 uniform segments 1.43x and 93/100, on 28 1.20x and "
        "98/100; singular at 16 segments (a wrap bends > 90 deg per joint there)",
    )


@dataclass
class FellConfig:
    """The fell: last weft plus the row of knots before, as a rigid surface."""

    z_top: float = F(0.0, -0.01, 0.01, "height of the fell surface")
    thickness: float = F(3e-3, 0.5e-3, 0.02, "fell box thickness")
    depth: float = F(6e-3, 1e-3, 0.05, "fell extent along y (front to back)")
    weft_radius: float = F(0.4e-3, 0.1e-3, 2e-3, "radius of the last weft line, drawn on the fell")
    friction: float = F(0.8, 0.0, 2.0, "yarn–fell friction (wool pile on the previous row and the cotton weft)")
    neighbour_knot: bool = F(
        False,
        doc="reserve static capsules for the previous knot of the row, two pitches to the left, placed at reset "
        "from options['neighbour_knot'] (LoomCycle turns this on; knotenv/sim/neighbour_knot.py)",
    )
    neighbour_knot_radius: float = F(
        0.4e-3,
        0.1e-3,
        2e-3,
        "radius of the neighbour knot's yarn, m: the 0.5 mm pile yarn flattened 20 % by its own beat-up (a design "
        "assumption; no source for wool's compression was found). 4 x 8 star at L1: 0.5 mm verified 27/32 at seeds "
        "0 and 1, 0.4 mm 31/32 and 30/32 (docs/loom.md)",
    )
    neighbour_knot_solref: float = F(
        0.01,
        1e-4,
        0.1,
        "contact time constant of the yarn on the neighbour knot, s: softer than the scene's 2 ms so the two "
        "wool yarns can flatten where they share the gap between pairs (docs/loom.md)",
    )
    neighbour_knot_solimp: tuple = F(
        (0.3, 0.9, 0.6e-3, 0.5, 2.0),
        doc="contact impedance of the yarn on the neighbour knot: compliant wool on wool, stiffening over 0.6 mm. "
        "Measured: the new yarn presses 0.46-0.83 mm into it at 19-63 mN (standard, L1 seeds 4, 5); with the "
        "scene's stiff values the 4 x 8 star at L1 verified 22/32 knots, with these 27/32 (docs/loom.md)",
    )
