"""The drives of the loom mechanisms: the trapezoidal motion profile, a servo's record, the Geneva law, the faults."""

from __future__ import annotations

import math
from dataclasses import dataclass


class MechanismFault(RuntimeError):
    """A mechanism phase did not reach its goal in ``sim.phase_timeout`` of simulated time (or a detected fault).

    ``cause`` names it for the failure counts: ``"timeout"``, ``"weft_break"`` or ``"knife"``.
    """

    cause = "timeout"


class WeftBreak(MechanismFault):
    """The weft broke during a pass; the weft stop motion halted the loom (``faults.weft_break``)."""

    cause = "weft_break"


class KnifeFault(MechanismFault):
    """The knife jammed on every retry (``faults.knife_fail``, ``faults.knife_retries``); the loom halted."""

    cause = "knife"


def geneva_angle(phi: float, n: int) -> tuple[float, float]:
    """Wheel angle and d(wheel)/d(driver) of an external Geneva drive with ``n`` slots.

    The driver starts in dwell at ``phi = 0``; each revolution indexes the wheel by
    2π/n, the pin being engaged for ``|phi mod 2π − π| < π/2 − π/n``.
    """
    lam = math.sin(math.pi / n)
    turns = math.floor(phi / (2 * math.pi))
    psi = phi - 2 * math.pi * turns - math.pi
    half = math.pi / 2 - math.pi / n
    base = turns * 2 * math.pi / n
    if psi <= -half:
        return base, 0.0
    if psi >= half:
        return base + 2 * math.pi / n, 0.0
    beta = math.atan2(lam * math.sin(psi), 1.0 - lam * math.cos(psi))
    dbeta = lam * (math.cos(psi) - lam) / (1.0 - 2 * lam * math.cos(psi) + lam * lam)
    return base + math.pi / n + beta, dbeta


@dataclass
class Trapezoid:
    """Trapezoidal (or triangular) velocity profile from q0 to q1."""

    q0: float
    q1: float
    vmax: float
    amax: float

    def __post_init__(self):
        d = abs(self.q1 - self.q0)
        self.sign = 1.0 if self.q1 >= self.q0 else -1.0
        if d <= self.vmax**2 / self.amax:
            self.ta = math.sqrt(d / self.amax)
            self.vp = self.amax * self.ta
            self.tc = 0.0
        else:
            self.ta = self.vmax / self.amax
            self.vp = self.vmax
            self.tc = (d - self.vmax * self.ta) / self.vmax
        self.duration = 2 * self.ta + self.tc

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Position, velocity and acceleration of the profile at time ``t``."""
        a, ta, tc, vp = self.amax, self.ta, self.tc, self.vp
        if t <= 0:
            return self.q0, 0.0, 0.0
        if t >= self.duration:
            return self.q1, 0.0, 0.0
        if t < ta:
            s, v, acc = 0.5 * a * t * t, a * t, a
        elif t < ta + tc:
            s, v, acc = 0.5 * a * ta * ta + vp * (t - ta), vp, 0.0
        else:
            tr = self.duration - t
            s, v, acc = abs(self.q1 - self.q0) - 0.5 * a * tr * tr, a * tr, -a
        return self.q0 + self.sign * s, self.sign * v, self.sign * acc


@dataclass
class Servo:
    name: str
    qadr: int
    dadr: int
    act: int
    mass: float  # effective inertia seen by the drive (kg or kg·m²)
    limit: float  # force / torque limit
    vmax: float
    amax: float
    tol: float


@dataclass
class PhaseRecord:
    mechanism: str
    phase: str
    start: float  # s, mechanism-model clock
    duration: float  # s


__all__ = ["KnifeFault", "MechanismFault", "PhaseRecord", "Servo", "Trapezoid", "WeftBreak", "geneva_angle"]
