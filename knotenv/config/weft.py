"""The next weft of the carpet and the hold test a knot is judged by (``bare`` or ``woven``).

A knotted carpet holds its knots with its own structure: after each row of knots the weft is passed through the
open shed above the row, beaten down onto the knots by the sley, and locked when the shed changes (thesis,
weaving process: "In each row, after the weft threads are passed, knots are hammered down to supply strength in
the carpet"). The ``woven`` hold test rebuilds exactly that over the knot before pulling it
(:mod:`knotenv.knots.hold_tests`); the weft's builder is :mod:`knotenv.sim.weft`.
"""

from __future__ import annotations

from dataclasses import dataclass

from knotenv.configtree import ConfigError, F


def _dent_friction(path: str, value):
    """-1 (the weft's own friction) or a friction coefficient in [0, 2]."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value == -1 or 0.0 <= value <= 2.0):
        raise ConfigError(f"{path}={value!r} is not allowed; give -1 (weft.friction) or a number in [0, 2]")
    return float(value)


@dataclass
class WeftConfig:
    """The next weft over the knot: a tensioned cotton weft, its carrier, the sley's beat-up and the shed."""

    radius: float = F(
        0.4e-3, 0.1e-3, 2e-3, "weft radius, m: both picks of a row together, as the loom's beaten weft and the fell's"
    )
    tension: float = F(
        1.0,
        0.05,
        50.0,
        "weft tension while it is laid and beaten, N (a design assumption: the carrier's bobbin brake; a weft "
        "is laid far slacker than the 15 N warps)",
    )
    segments: int = F(
        12,
        4,
        64,
        "capsule links of the weft (1.5 window widths long): 12 give one link per pitch, laid with a joint at each "
        "warp, where a woven weft bends round it, and each link across a gap, under a dent",
    )
    linear_density: float = F(2e-4, 1e-5, 1e-2, "weft mass per length before mass_scale, kg/m (cotton, ~200 tex)")
    mass_scale: float = F(
        1000.0,
        1.0,
        1e5,
        "crutch: weft mass multiplier (gravity-compensated), so a wave along the tensioned weft crosses a link in "
        "more than a step: sqrt(tension / (linear_density x mass_scale)) x timestep < link (1 N, 1 ms, 2.5 mm: "
        "needs >= 800)",
    )
    contact_margin: float = F(
        1e-4,
        0.0,
        1e-3,
        "crutch: the weft's contacts act from this far before touching, m (a contact shell round the weft). A pile "
        "tail that springs against the weft moves 0.2 mm in one 1 ms step and would be inside it before its contact "
        "exists; measured (fast, L1, 6 seeds): 0 gives weft-yarn overlaps up to 0.27 mm, 0.1 mm at most 0.08 mm",
    )
    friction: float = F(
        0.45,
        0.0,
        2.0,
        "friction of the weft on the pile yarn and on the warps (cotton on wool and on cotton, 0.3-0.6)",
    )
    dent_friction: float = F(
        -1.0,
        doc="friction of the sley's dents on the weft they press, -1 = weft.friction (steel reed on cotton is "
        "about 0.3): at weft.friction 0.8 dents that grip the weft as hard drive the beat unstable (fast, level 0), "
        "and with 0.3 the Persian knot holds there (docs/explanation/hold-tests.md)",
        check=_dent_friction,
    )
    beat_force_per_width: float = F(
        333.0,
        1.0,
        1e5,
        "the sley's beat-up force per metre of weft, N/m: the one beat-up force of the knot env's woven test and "
        "the loom cycle's sley press, which presses this times its patch's width (warps x pitch). 333 N/m spreads "
        "a 40 N press (a design assumption for a desktop loom, docs/explanation/loom.md) over 48 warps at 2.5 mm",
    )
    insertion_height: float = F(
        20e-3,
        3e-3,
        0.04,
        "height above the fell where the carrier passes the weft through the open shed, m: above the knot, where "
        "the shed (shed_half_angle) holds each warp 1.4 mm from the weft's line, 0.5 mm clear of the weft",
    )
    shed_half_angle: float = F(
        4.0,
        0.5,
        20.0,
        "angle of each warp leg of the open shed to the warp sheet, deg: 90 - the loom's working angle of 86 deg "
        "(thesis App. A)",
    )
    carrier_speed: float = F(0.5, 0.01, 5.0, "weft carrier speed through the shed, m/s (the loom's weft.drive.speed)")
    shed_time: float = F(0.05, 0.005, 1.0, "time the heddle takes to open or change the shed in the test, s")
    beat_time: float = F(
        0.15, 0.02, 2.0, "time of the sley's stroke from above the weft to just above a seated knot's weft, s"
    )
    beat_speed: float = F(
        5e-3,
        1e-3,
        1.0,
        "speed of the sley's dents from there on, until each stops on its weft, m/s: a landing nearly at rest; at "
        "twice this speed the weft snaps off the right tail onto the knot and overlaps the yarn by 0.24 mm",
    )
    lock_time: float = F(0.1, 0.0, 2.0, "time the dents keep pressing once the shed has changed over the weft, s")
