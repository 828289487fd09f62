"""The knotted carpet grid of the loom-cycle env as a growing Rerun image.

``info["carpet"]`` is a list of rows (row 0 = first woven, drawn at the *bottom*,
as on the loom), each a list of cells: ``None`` (not knotted yet) or a dict with
``class`` ("symmetric"/"asymmetric"/"none"), a colour (``rgb``, or ``color`` when it
is an RGB tuple in 0–1 or 0–255 or a ``"#rrggbb"`` string; the loom env's ``color``
is a palette index, its ``rgb`` the colour), ``holds`` (bool or None), ``time`` and
optionally ``verified`` and ``target_color``. Every cell is ``CELL`` px square with a
1 px dark border. Knotted cells show their colour; a failed knot (``holds`` False,
class ``"none"``, ``verified`` False, or ``color`` ≠ ``target_color``) is darkened and
crossed; cells still to knot show the target pattern dimmed (or dark grey).
Missing keys are tolerated: this only draws what is there.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

CELL = 8
EMPTY_RGB = np.array([45, 45, 45], dtype=np.uint8)
BORDER_RGB = np.array([20, 20, 20], dtype=np.uint8)


def parse_color(c) -> np.ndarray | None:
    """``"#rrggbb"``, (r, g, b) in 0–1 or 0–255 → uint8 (3,); None if it cannot be read (e.g. a palette index)."""
    if c is None or isinstance(c, (int, float, np.integer, np.floating)):
        return None
    if isinstance(c, str):
        h = c.lstrip("#")
        if len(h) != 6:
            return None
        try:
            return np.array([int(h[i : i + 2], 16) for i in (0, 2, 4)], dtype=np.uint8)
        except ValueError:
            return None
    a = np.asarray(c, dtype=float).ravel()[:3]
    if a.size != 3 or not np.all(np.isfinite(a)):
        return None
    if np.all(a <= 1.0):
        a = a * 255.0
    return np.clip(np.round(a), 0, 255).astype(np.uint8)


def cell_color(cell: dict) -> np.ndarray | None:
    """The knot's yarn colour: ``rgb`` if present (the loom env's palette colour), else ``color``."""
    for key in ("rgb", "color"):
        c = parse_color(cell.get(key))
        if c is not None:
            return c
    return None


def cell_failed(cell) -> bool:
    """A knotted cell that does not count for the pattern (checks only the keys that are present)."""
    if not isinstance(cell, dict):
        return False
    wrong_colour = "target_color" in cell and "color" in cell and cell["color"] != cell["target_color"]
    return cell.get("holds") is False or cell.get("class") == "none" or cell.get("verified") is False or wrong_colour


def _pattern_color(pattern, r: int, c: int) -> np.ndarray | None:
    if pattern is None:
        return None
    try:
        return parse_color(pattern[r][c])
    except (IndexError, TypeError, KeyError):
        return None


def carpet_image(grid, target_pattern=None, cell: int = CELL) -> np.ndarray:
    """(rows·cell, cols·cell, 3) uint8 image of the grid (row 0 at the bottom)."""
    rows = len(grid)
    cols = max([len(r) for r in grid if r is not None] + [0])
    if target_pattern is not None:
        rows = max(rows, len(target_pattern))
        cols = max(cols, max((len(r) for r in target_pattern), default=0))
    img = np.empty((max(rows, 1) * cell, max(cols, 1) * cell, 3), dtype=np.uint8)
    img[:] = BORDER_RGB
    for r in range(rows):
        row = grid[r] if r < len(grid) and grid[r] is not None else []
        for c in range(cols):
            cell_d = row[c] if c < len(row) else None
            y0 = (rows - 1 - r) * cell
            x0 = c * cell
            tile = img[y0 + 1 : y0 + cell, x0 + 1 : x0 + cell]
            target = _pattern_color(target_pattern, r, c)
            if not isinstance(cell_d, dict):
                tile[:] = EMPTY_RGB if target is None else (0.35 * target + 0.65 * EMPTY_RGB).astype(np.uint8)
                continue
            color = cell_color(cell_d)
            color = color if color is not None else (target if target is not None else np.array([200, 200, 200]))
            if cell_failed(cell_d):
                tile[:] = (0.5 * color).astype(np.uint8)
                mark = np.array([0, 0, 0] if float(np.mean(color)) > 100 else [255, 255, 255], dtype=np.uint8)
                n = tile.shape[0]
                i = np.arange(n)
                tile[i, i] = mark
                tile[i, n - 1 - i] = mark
            else:
                tile[:] = color
    return img


def log_carpet(stream: rr.RecordingStream, grid, target_pattern=None, path: str = "carpet/image"):
    """Log the grid as an image at ``path`` and knot counts at ``plots/carpet/knots|failed``."""
    if grid is None:
        return
    stream.log(path, rr.Image(carpet_image(grid, target_pattern)))
    cells = [c for row in grid if row for c in row if isinstance(c, dict)]
    stream.log("plots/carpet/knots", rr.Scalars(float(len(cells))))
    stream.log("plots/carpet/failed", rr.Scalars(float(sum(cell_failed(c) for c in cells))))


def _signature(grid) -> tuple:
    return tuple(
        tuple(
            None if not isinstance(c, dict) else (c.get("class"), c.get("holds"), str(c.get("color")), c.get("time"))
            for c in (row or ())
        )
        for row in grid
    )


class CarpetTracker:
    """Re-logs the carpet only when a cell changed (it changes once per knot, not per step)."""

    def __init__(self, stream: rr.RecordingStream, target_pattern=None):
        self.stream = stream
        self.target_pattern = target_pattern
        self._last = None

    def update(self, grid, target_pattern=None):
        try:
            sig = _signature(grid)
        except TypeError:
            return
        if sig == self._last:
            return
        self._last = sig
        log_carpet(self.stream, grid, target_pattern if target_pattern is not None else self.target_pattern)
