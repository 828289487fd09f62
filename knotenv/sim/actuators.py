"""The public description of the weaver's drives: what a policy may know about the actuators.

Policies (scripted or learned) and tools read :class:`Actuator` entries (name, kind, SI unit,
target range, home target) from ``env.unwrapped.actuators``; they never reach into the
simulator. The list is read off the compiled model, so it cannot drift from the MjSpec
builders, and the env's action and observation layouts are derived from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from knotenv.sim.fast import clip

GRIP, SLIDE, HINGE = "grip", "slide", "hinge"
UNITS = {GRIP: "m", SLIDE: "m", HINGE: "rad"}
GRIPS = ("finger_grip", "pile_grip")  # jaw drives: action +1 closes (the jaw's low end)
PARKED_LOW = ("spreader_reach", "pile_reach", "spreader_open")  # home at the low end of travel


@dataclass(frozen=True)
class Actuator:
    """One position-controlled drive. ``low``/``high``/``home`` are joint targets in ``unit``."""

    name: str
    kind: str  # grip | slide | hinge
    unit: str  # m | rad
    low: float
    high: float
    home: float

    @property
    def closes_at_low(self) -> bool:
        return self.kind == GRIP


def describe(model: mujoco.MjModel, names: tuple[str, ...], prefix: str) -> tuple[Actuator, ...]:
    """The actuators ``names`` (without ``prefix``) of ``model``, in that order."""
    out = []
    for n in names:
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + n)
        if a < 0:
            raise ValueError(f"actuator {prefix + n!r} is not in the model")
        lo, hi = (float(v) for v in model.actuator_ctrlrange[a])
        jtype = model.jnt_type[model.actuator_trnid[a, 0]]
        kind = GRIP if n in GRIPS else HINGE if jtype == mujoco.mjtJoint.mjJNT_HINGE else SLIDE
        home = hi if kind == GRIP else lo if n in PARKED_LOW else float(np.clip(0.0, lo, hi))
        out.append(Actuator(n, kind, UNITS[kind], lo, hi, home))
    return tuple(out)


def to_action(acts: tuple[Actuator, ...], targets: np.ndarray) -> np.ndarray:
    """SI targets → normalized actions in [-1, 1] (grips: +1 closes)."""
    lo, sign, _, span = _arrays(acts)
    return clip(sign * (2.0 * (np.asarray(targets) - lo) / span - 1.0), -1.0, 1.0)


def from_action(acts: tuple[Actuator, ...], action: np.ndarray) -> np.ndarray:
    """Normalized actions in [-1, 1] → SI targets (grips: +1 closes)."""
    lo, sign, half_span, _ = _arrays(acts)
    return lo + (sign * np.asarray(action, dtype=np.float64) + 1.0) * half_span  # (x 0.5 is exact: the same bits)


_ARRAYS: dict[int, tuple] = {}  # id(list) -> (list, arrays): the list is kept, so its id is never reused


def _arrays(acts: tuple[Actuator, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_build_arrays` of a drive list (built once per list: the env maps an action every step).

    Looked up by identity: a ``functools.cache`` hashed all 12 frozen drives on every call (4 µs per action).
    """
    hit = _ARRAYS.get(id(acts))
    if hit is not None and hit[0] is acts:
        return hit[1]
    out = _build_arrays(acts)
    if len(_ARRAYS) > 1024:  # envs rebuilt on every randomized reset: keep the cache bounded
        _ARRAYS.clear()
    _ARRAYS[id(acts)] = (acts, out)
    return out


def _build_arrays(acts: tuple[Actuator, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Low end, sign (-1 where +1 closes at the low end), half the range and the range of each drive."""
    lo = np.array([a.low for a in acts])
    hi = np.array([a.high for a in acts])
    sign = np.array([-1.0 if a.closes_at_low else 1.0 for a in acts])
    span = hi - lo
    half_span = 0.5 * span  # (the same bits as 0.5 * (hi - lo))
    for x in (lo, sign, half_span, span):
        x.flags.writeable = False
    return lo, sign, half_span, span
