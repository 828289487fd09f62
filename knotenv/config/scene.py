"""The scene's materials and geometry: the warps, the pile yarn and the fell (thesis §6.1, App. A)."""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.config.sim import ContactConfig
from knotenv.configtree import F, section


@dataclass
class LinkCrutches:
    """The numerical crutches on the links of a capsule chain (docs/explanation/numerical-crutches.md)."""

    mass_scale: float = F(100.0, 1.0, 1e5, "crutch: link mass multiplier")
    damping: float = F(2e-4, 0.0, 1.0, "crutch: damping on the joints between links, N·m·s/rad")
    armature: float = F(1e-8, 0.0, 1e-3, "crutch: rotor inertia on the joints between links, kg·m²")


@dataclass
class WarpConfig:
    """The loom window: target warp pair plus neighbours (thesis §6.1, App. A)."""

    n_neighbours: int = F(
        2,
        0,
        4,
        "neighbour warps modelled on each side of the target pair: the spreader jaws and fingers reach the first two",
    )
    pitch: float = F(2.5e-3, 0.63e-3, 10e-3, "warp centre spacing, m: 800 warps over the 2 m loom width (thesis §6.1)")
    radius: float = F(0.5e-3, 0.1e-3, 2e-3, "warp radius, m: cotton warp of about 1 mm diameter")
    tension: float = F(15.0, 0.1, 100.0, "tension per warp, N (thesis: about 15 N)")
    break_tension: float = F(
        60.0,
        1.0,
        500.0,
        "warp tension at which the episode fails as a warp break, N: a design limit at 4 × the working tension",
    )
    z_bottom: float = F(
        -0.01, -0.1, 0.0, "lower end of the simulated warp window, m: inside the woven part, below the fell surface"
    )
    z_top: float = F(0.05, 0.01, 0.3, "upper end of the simulated warp window, m: above the spreader and the fingers")
    target_segments: int = F(6, 2, 40, "capsule links per target warp; they bend where the yarn wraps them")
    neighbour_segments: int = F(
        2, 1, 40, "capsule links per neighbour warp; a neighbour only deflects under the spreader"
    )
    neighbour_model: str = F(
        "chain",
        choices=("chain", "static"),
        doc="speed lever: 'chain' = tensioned links like the targets; 'static' = one rigid capsule fixed to the loom "
        "(no DoF, its tension reads as warp.tension). chain, so the break check and the tension reward see every "
        "warp",
    )
    linear_density: float = F(
        1e-3, 1e-5, 1e-1, "warp mass per length before warp.links.mass_scale, kg/m: cotton warp of about 1 g/m"
    )
    links: LinkCrutches = section(
        lambda: LinkCrutches(mass_scale=100.0, damping=2e-4, armature=1e-8),
        doc="crutch: heavier, damped warp links with rotor inertia: light links on stiff constraints chatter, and a "
        "bare chain blows up on its first steps",
    )
    friction: float = F(
        0.45,
        0.0,
        2.0,
        "yarn–warp sliding friction coefficient: wool on cotton is 0.3–0.6; it wins over the warp's by contact "
        "priority",
    )


@dataclass
class YarnConfig:
    """The cut pile yarn (wool) as presented by the pile preparation system (Fig. 6.17)."""

    length: float = F(0.030, 0.015, 0.06, "cut pile length, m: 25–35 mm per knot in hand-knotted carpets")
    radius: float = F(0.5e-3, 0.1e-3, 1.5e-3, "yarn radius, m: wool pile yarn of about 1 mm diameter")
    segments: int = F(
        20,
        8,
        96,
        "capsule segments along the yarn: with yarn.tail_segments 2, a core of 16 × 1.25 mm, the chord a tight wrap "
        "round a 1 mm warp needs",
    )
    bending_stiffness: float = F(
        1e-8, 1e-10, 1e-4, "bending stiffness EI, N·m²: wool yarn is 0.1–1 cN·mm² (1e-9–1e-8 N·m²)"
    )
    density: float = F(
        650.0, 50.0, 3000.0, "bulk density of the yarn, kg/m³: wool fibre (1310 kg/m³) at a packing of about 0.5"
    )
    links: LinkCrutches = section(
        lambda: LinkCrutches(mass_scale=300.0, damping=2e-6, armature=1e-10),
        doc="crutch: the yarn's segments, gravity-compensated: a 15 mg yarn is too light for stiff contacts at these "
        "timesteps; the damping keeps released tails from ringing, the rotor inertia a yarn end squeezed between a "
        "warp and a finger from blowing the solver up",
    )
    friction: float = F(0.45, 0.05, 2.0, "yarn–yarn sliding friction coefficient: wool on wool")
    self_collision: bool = F(
        True,
        doc="yarn–yarn contact between segments more than yarn.self_exclude apart: without it the yarn passes through "
        "itself and no knot holds",
    )
    self_exclude: int = F(
        2, 1, 8, "segments within this index distance never collide: chain neighbours overlap at their joints"
    )
    tail_segments: int = F(
        2,
        0,
        16,
        "speed lever: segments on each free tail, beyond the middle yarn.core_length, longer than the core's; only "
        "the core holds the wraps, so only it needs short chords (0: uniform segments of yarn.length / yarn.segments)",
    )
    core_length: float = F(
        0.02,
        0.005,
        0.06,
        "with yarn.tail_segments > 0: length of the yarn's middle stretch, m, split into yarn.segments − 2 × "
        "yarn.tail_segments equal segments; the wraps lie within about ±8.3 mm of the middle",
    )
    joint_type: str = F(
        "hinge_pair",
        choices=("ball", "hinge_pair"),
        doc="speed lever: 'hinge_pair' joins segments by two bending hinges (no twist, 1 DoF fewer per joint) instead "
        "of a 'ball' joint; the knot stays as tight with noslip for the pull only. Singular where a wrap bends "
        "over 90° per joint (too few segments)",
    )


@dataclass
class FellConfig:
    """The fell: last weft plus the row of knots before, as a rigid surface."""

    z_top: float = F(0.0, -0.01, 0.01, "height of the fell surface (the last woven row), m")
    thickness: float = F(3e-3, 0.5e-3, 0.02, "thickness of the fell box, m")
    depth: float = F(6e-3, 1e-3, 0.05, "extent of the fell along y (front to back), m")
    weft_radius: float = F(0.4e-3, 0.1e-3, 2e-3, "radius of the last weft, drawn on the fell, m")
    friction: float = F(
        0.8, 0.0, 2.0, "yarn–fell friction coefficient: the wool pile on the previous row and the cotton weft"
    )
    neighbour_knot: bool = F(
        False,
        doc="reserve static capsules for the previous knot of the row, two pitches to the left, placed at reset from "
        "options['neighbour_knot'] (LoomCycle turns it on; knotenv/sim/neighbour_knot.py)",
    )
    neighbour_knot_radius: float = F(
        0.4e-3,
        0.1e-3,
        2e-3,
        "radius of the neighbour knot's yarn, m: the 0.5 mm pile yarn flattened 20 % by its own beat-up (a design "
        "assumption; no source for wool's compression was found)",
    )
    neighbour_knot_contact: ContactConfig = section(
        lambda: ContactConfig(solref=0.01, solimp=(0.3, 0.9, 0.6e-3, 0.5, 2.0)),
        doc="crutch: the softness of the yarn on the neighbour knot: a 10 ms time constant, softer than the scene's "
        "2 ms, stiffening over 0.6 mm, so two wool yarns can flatten where they share the gap between pairs",
    )
