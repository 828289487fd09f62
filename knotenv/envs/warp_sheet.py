"""The loom's warp sheet: where each warp of the patch stands and how hard it is pulled (issue #13).

The loom env (``knotenv/LoomCycle-v0``) draws one :class:`WarpSheet` per patch. At randomize 0 it is
nominal: every warp one ``warp.pitch`` from the next, every warp at ``warp.tension``. At randomize ≥ 1
each warp gets its own dent-position error and its own tension, from the same tolerance table the knot
env draws from (:mod:`knotenv.envs.randomize`):

* position error of each warp: uniform ±½ × the level's relative pitch tolerance × pitch (±0.05 mm at
  level 1). The spacing of a pair, the difference of two such errors, then stays within the level's
  pitch tolerance (±4 %), as when the knot env draws a pitch alone;
* tension of each warp: uniform over the level's tension band (13–17 N at level 1).

Each knot is tied in the sheet's window around its pair: the knot env gets a :class:`WarpWindow` as
reset option ``warps`` and takes the pitch, the warp offsets and the per-warp tensions from it instead
of drawing its own (its other tolerances, friction, pile length, bending stiffness and pile pose, it
still draws per knot). Neighbouring knots thus see the same warps where their windows overlap.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np

from knotenv.config import KnotEnvConfig, WarpConfig
from knotenv.configtree import check_value
from knotenv.envs.randomize import LEVELS  # the one tolerance table
from knotenv.loom.builder import patch_x
from knotenv.sim.scene import ScenePose
from knotenv.sim.warps import window_x

WINDOW_KEYS = ("pitch", "dx", "tension", "left_pair_x")


@dataclass(frozen=True)
class WarpWindow:
    """The loom's warps around one knot pair, in that pair's frame (x from the pair's middle)."""

    pitch: float  # centre spacing of the target pair, m
    dx: tuple  # (W,) each window warp's x offset from its place on a grid of ``pitch``, m (targets: 0)
    tension: tuple  # (W,) tension of each window warp, N
    left_pair_x: float  # middle of the pair to the left (where the previous knot of the row sits), m


@dataclass(frozen=True)
class WarpSheet:
    """Every warp of the patch, left to right: x in the loom frame (m) and tension (N)."""

    x: np.ndarray
    tension: np.ndarray

    @classmethod
    def nominal(cls, n_warps: int, pitch: float, tension: float) -> WarpSheet:
        return cls(patch_x(n_warps, pitch), np.full(n_warps, float(tension)))

    @classmethod
    def draw(cls, n_warps: int, pitch: float, tension: float, level: int, rng: np.random.Generator) -> WarpSheet:
        """The sheet at randomization ``level`` (0: nominal, no draw)."""
        if level not in LEVELS:
            raise ValueError(f"randomize={level!r} is not allowed; choose one of {sorted(LEVELS)}")
        sheet = cls.nominal(n_warps, pitch, tension)
        r = LEVELS[level]
        if r is None:
            return sheet
        err = rng.uniform(-0.5, 0.5, n_warps) * r.pitch * pitch
        t = tension * rng.uniform(*r.tension, n_warps)
        return cls(sheet.x + err, t)

    def window(self, j: int, n_neighbours: int) -> WarpWindow:
        """The window of the pair (``j``, ``j + 1``): ``n_neighbours`` warps each side, as the knot env builds it.

        Raises ValueError if the window reaches past the sheet.
        """
        lo, hi = j - n_neighbours, j + 1 + n_neighbours
        if lo < 0 or hi >= len(self.x):
            raise ValueError(
                f"the window of pair ({j}, {j + 1}) with {n_neighbours} neighbours each side needs warps {lo}..{hi}; "
                f"the sheet has 0..{len(self.x) - 1} (more selvedge warps, or fewer warp.n_neighbours)"
            )
        mid = 0.5 * (self.x[j] + self.x[j + 1])
        pitch = float(self.x[j + 1] - self.x[j])
        dx = self.x[lo : hi + 1] - mid - window_x(n_neighbours, pitch)
        left = 0.5 * (self.x[j - 2] + self.x[j - 1]) - mid if j >= 2 else -2.0 * pitch
        return WarpWindow(pitch, tuple(dx.tolist()), tuple(self.tension[lo : hi + 1].tolist()), float(left))


def as_window(value) -> WarpWindow:
    """A :class:`WarpWindow`, or a dict with its fields (``pitch``, ``dx``, ``tension``, ``left_pair_x``)."""
    if isinstance(value, WarpWindow):
        return value
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(WINDOW_KEYS))
        missing = [k for k in WINDOW_KEYS if k not in value]
        if unknown or missing:
            raise ValueError(
                f"options['warps'] needs exactly the keys {list(WINDOW_KEYS)}; unknown {unknown}, missing {missing}"
            )
        return WarpWindow(**value)
    raise ValueError(f"options['warps'] must be a WarpWindow or a dict, got {type(value).__name__}")


def apply_window(cfg: KnotEnvConfig, pose: ScenePose, window) -> tuple[KnotEnvConfig, ScenePose]:
    """The episode's config and pose with the loom's warps: pitch, per-warp x offsets and tensions.

    ``warp.tension`` becomes the mean of the target pair's (the nominal for the tension penalty); the
    scene builds every warp with its own. Values outside the config's ranges are refused, naming the field.
    """
    w = as_window(window)
    fields = {f.name: f for f in dataclasses.fields(WarpConfig)}
    n = 2 * cfg.warp.n_neighbours + 2
    pitch = check_value("options['warps'].pitch (warp.pitch)", fields["pitch"], w.pitch)
    if pitch <= 2 * cfg.warp.radius * 1.05:
        raise ValueError(
            f"options['warps'].pitch={pitch!r} leaves no gap between warps of radius {cfg.warp.radius!r}; "
            f"allowed > {2 * cfg.warp.radius * 1.05!r}"
        )
    dx, tension = np.asarray(w.dx, dtype=float), np.asarray(w.tension, dtype=float)
    for name, arr in (("dx", dx), ("tension", tension)):
        if arr.shape != (n,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"options['warps'].{name} must be {n} finite numbers (one per window warp), got {arr}")
    if np.max(np.abs(dx)) >= 0.5 * pitch:
        raise ValueError(f"options['warps'].dx must stay within ±pitch/2 = ±{0.5 * pitch!r} m, got {dx}")
    for i, t in enumerate(tension):
        check_value(f"options['warps'].tension[{i}] (warp.tension)", fields["tension"], float(t))
        if t >= cfg.warp.break_tension:
            raise ValueError(
                f"options['warps'].tension[{i}]={t!r} is at or over warp.break_tension={cfg.warp.break_tension!r}"
            )
    if not np.isfinite(w.left_pair_x) or not -3.0 * pitch < w.left_pair_x < -pitch:
        raise ValueError(f"options['warps'].left_pair_x={w.left_pair_x!r} must lie in (-3, -1) × pitch")
    c = copy.deepcopy(cfg)
    c.warp.pitch = float(pitch)
    tl, tr = cfg.warp.n_neighbours, cfg.warp.n_neighbours + 1
    c.warp.tension = float(0.5 * (tension[tl] + tension[tr]))
    return c, dataclasses.replace(pose, warp_dx=dx, warp_tension=tension)
