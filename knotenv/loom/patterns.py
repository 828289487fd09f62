"""Carpet patterns in (built-in motifs, text grids, PNG) and the woven carpet out.

A :class:`Pattern` is a grid of colour indices (``grid[r][k]``: row ``r`` is the
``r``-th row woven, ``k`` the knot from the left) plus a palette of ``#rrggbb``
colours; palette index ``i`` is colour tube ``i`` of the pile preparation.
Row 0 is the first line of a text file and the top row of a PNG; pictures
are drawn the same way round.

**Built-in motifs** (:data:`MOTIFS`) are small grids drawn after the ornaments
of thesis Tables 5.1–5.3 (star, eye, ram's horn, tree of life, hook, chest),
in natural-dye colours named in §5.2 (madder red, woad blue, chamomile yellow,
walnut brown) plus undyed ivory and a woad-over-chamomile green. A motif becomes
any R×K with ``fit="sample"`` (nearest-neighbour sampling of the whole motif:
cell (r, k) takes the motif cell at ``floor((r + ½)·R₀/R), floor((k + ½)·K₀/K)``,
so a small patch shows the whole ornament coarsely and a large one enlarges it)
or ``fit="tile"`` (the motif repeated as a field pattern, cropped from the top
left).

**Text grid** (``.txt``): one line per row, one character per knot, and a
legend in a header comment::

    # palette: R=#b22222 B=#2f4f8f .=#f2ead3
    ..R..
    .RBR.

Lines starting with ``#`` are comments (``# palette:`` lines may repeat and
add to the legend, in order: the legend's order is the tube order); blank lines
are skipped; trailing spaces are stripped; ``#`` and space cannot be colour
characters. **PNG**: one pixel per knot, any mode PIL can convert to RGB;
the palette is the distinct colours in order of first appearance (row-major);
transparent pixels are refused.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from knotenv.atomic import atomic_write as _atomic_write
from knotenv.loom.motifs import DYES, MOTIFS
from knotenv.loom.motifs import LEGEND as _LEGEND


class PatternError(ValueError):
    """A pattern cannot be read or does not fit the loom. The message says what and where."""


_HEX = re.compile(r"^#[0-9a-fA-F]{6}$")


def _check_hex(c: str, where: str) -> str:
    if not isinstance(c, str) or not _HEX.match(c):
        raise PatternError(f"{where}: colour {c!r} must look like #rrggbb")
    return c.lower()


def hex_to_rgb(c: str) -> tuple[int, int, int]:
    return int(c[1:3], 16), int(c[3:5], 16), int(c[5:7], 16)


@dataclass
class Pattern:
    grid: np.ndarray  # (R, K) int colour indices into palette
    palette: list[str]  # "#rrggbb" per tube
    name: str = "pattern"

    def __post_init__(self):
        g = np.asarray(self.grid)
        if g.ndim != 2 or g.size == 0:
            raise PatternError(f"pattern {self.name!r}: the grid must be a non-empty rows × knots array")
        if not np.issubdtype(g.dtype, np.integer):
            raise PatternError(f"pattern {self.name!r}: grid entries must be colour indices (integers)")
        self.grid = g.astype(int)
        self.palette = [_check_hex(c, f"pattern {self.name!r}") for c in self.palette]
        if self.grid.min() < 0 or self.grid.max() >= len(self.palette):
            raise PatternError(
                f"pattern {self.name!r}: colour index {int(self.grid.max())} has no palette entry "
                f"(palette has {len(self.palette)} colours)"
            )

    @property
    def rows(self) -> int:
        return self.grid.shape[0]

    @property
    def knots(self) -> int:
        return self.grid.shape[1]

    def rgb(self, i: int) -> tuple[int, int, int]:
        return hex_to_rgb(self.palette[i])

    def colors_used(self) -> list[int]:
        return sorted({int(v) for v in self.grid.ravel()})

    def check_fits(self, palette_size: int, max_knots: int | None = None) -> Pattern:
        """Refuse a pattern with more colours than tubes, or wider than the loom window."""
        if len(self.palette) > palette_size:
            raise PatternError(
                f"pattern {self.name!r} has {len(self.palette)} colours but the pile preparation has "
                f"pattern.palette_size={palette_size} tubes; allowed at most {palette_size} colours"
            )
        if max_knots is not None and self.knots > max_knots:
            raise PatternError(
                f"pattern {self.name!r} is {self.knots} knots wide: it needs {2 * self.knots} warps plus the "
                f"selvedges, more than the loom has (loom.warps); allowed at most {max_knots} knots per row"
            )
        return self


# ---------------------------------------------------------------------------- built-ins
def _from_lines(lines, legend: dict[str, str], name: str) -> Pattern:
    chars = list(legend)
    pal = [legend[c] for c in chars]
    index = {c: i for i, c in enumerate(chars)}
    grid = np.array([[index[ch] for ch in line] for line in lines])
    return _compact(Pattern(grid, pal, name))


def _compact(p: Pattern) -> Pattern:
    """Drop palette entries the grid does not use (keeping their order)."""
    used = p.colors_used()
    remap = {old: new for new, old in enumerate(used)}
    grid = np.vectorize(remap.__getitem__)(p.grid)
    return Pattern(grid, [p.palette[i] for i in used], p.name)


def _overlap(n_out: int, n_in: int) -> np.ndarray:
    """(n_out, n_in) share of each output cell's extent covered by each input cell, both spread over [0, 1]."""
    a = np.arange(n_out + 1) / n_out
    b = np.arange(n_in + 1) / n_in
    lo = np.maximum(a[:-1, None], b[None, :-1])
    hi = np.minimum(a[1:, None], b[None, 1:])
    return np.clip(hi - lo, 0.0, None) * n_out


def resample(
    grid: np.ndarray, rows: int, knots: int, fit: str = "sample", ground: int | None = 0, ground_weight: float = 0.5
) -> np.ndarray:
    """A motif grid as ``rows × knots`` by area sampling or by tiling (see module doc).

    ``sample``: the motif is stretched over the patch and each knot takes the colour
    covering most of its area, the ``ground`` colour counted at ``ground_weight`` so
    thin lines of the ornament survive when the patch is smaller than the motif.
    """
    g = np.asarray(grid)
    r0, k0 = g.shape
    if fit == "tile":
        return g[np.ix_(np.arange(rows) % r0, np.arange(knots) % k0)]
    if fit != "sample":
        raise PatternError(f"fit={fit!r} is not allowed; choose one of ['sample', 'tile']")
    wr, wk = _overlap(rows, r0), _overlap(knots, k0)
    n_col = int(g.max()) + 1
    score = np.zeros((rows, knots, n_col))
    for c in range(n_col):
        score[..., c] = wr @ (g == c).astype(float) @ wk.T
    if ground is not None and ground < n_col:
        score[..., ground] *= ground_weight
    return np.argmax(score + 1e-9 * np.arange(n_col)[::-1], axis=-1)  # ties: the lower index


def builtin(name: str, rows: int | None = None, knots: int | None = None, fit: str = "sample") -> Pattern:
    """A built-in motif as ``rows × knots`` (default: its own size)."""
    if name not in MOTIFS:
        raise PatternError(f"unknown built-in pattern {name!r}; choose one of {sorted(MOTIFS)} or give a .txt/.png")
    legend = {c: DYES[n] for c, n in _LEGEND.items()}
    base = _from_lines(MOTIFS[name], legend, name)
    rows = base.rows if rows is None else _positive("rows", rows)
    knots = base.knots if knots is None else _positive("knots", knots)
    ground = base.palette.index(DYES["ivory"]) if DYES["ivory"] in base.palette else None
    return _compact(Pattern(resample(base.grid, rows, knots, fit, ground=ground), base.palette, name))


def _positive(what: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise PatternError(f"{what}={v!r} must be a positive integer")
    return int(v)


# ---------------------------------------------------------------------------- text grid
def parse_text(text: str, name: str = "text") -> Pattern:
    legend: dict[str, str] = {}
    lines: list[tuple[int, str]] = []
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip()
        if not line.strip():
            continue
        if line.lstrip().startswith("#"):
            body = line.lstrip()[1:].strip()
            if body.lower().startswith("palette:"):
                for item in body.split(":", 1)[1].split():
                    if "=" not in item or len(item.split("=", 1)[0]) != 1:
                        raise PatternError(f"{name} line {no}: palette entry {item!r} must look like C=#rrggbb")
                    ch, col = item.split("=", 1)
                    if ch in (" ", "#"):
                        raise PatternError(f"{name} line {no}: {ch!r} cannot be a colour character")
                    if ch in legend:
                        raise PatternError(f"{name} line {no}: colour character {ch!r} is defined twice")
                    legend[ch] = _check_hex(col, f"{name} line {no}")
            continue
        lines.append((no, line))
    if not lines:
        raise PatternError(f"{name}: the pattern is empty (no rows of knots)")
    if not legend:
        raise PatternError(f"{name}: no '# palette: C=#rrggbb ...' line gives the colours of the characters")
    width = len(lines[0][1])
    index = {c: i for i, c in enumerate(legend)}
    grid = []
    for no, line in lines:
        if len(line) != width:
            raise PatternError(f"{name} line {no}: row is {len(line)} knots wide, the first row is {width}")
        for col, ch in enumerate(line):
            if ch not in index:
                raise PatternError(
                    f"{name} line {no}, knot {col}: unknown colour character {ch!r}; the palette defines "
                    f"{''.join(legend)!r}"
                )
        grid.append([index[ch] for ch in line])
    return Pattern(np.array(grid), list(legend.values()), name)


_CHARS = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789"


def to_text(p: Pattern) -> str:
    chars = _CHARS[: len(p.palette)]
    head = "# palette: " + " ".join(f"{c}={col}" for c, col in zip(chars, p.palette, strict=True))
    body = ["".join(chars[v] for v in row) for row in p.grid]
    return "\n".join([f"# knotenv pattern {p.name}", head, *body]) + "\n"


# ---------------------------------------------------------------------------- PNG
def from_image(img: Image.Image, name: str = "image") -> Pattern:
    if img.width == 0 or img.height == 0:
        raise PatternError(f"{name}: the image is empty")
    if "A" in img.getbands() or img.mode in ("P", "PA") and "transparency" in img.info:
        a = np.asarray(img.convert("RGBA"))[..., 3]
        if (a < 255).any():
            r, k = np.argwhere(a < 255)[0]
            raise PatternError(f"{name}: pixel (row {r}, knot {k}) is transparent; every knot needs a colour")
    rgb = np.asarray(img.convert("RGB"))
    palette: list[str] = []
    index: dict[tuple, int] = {}
    grid = np.empty(rgb.shape[:2], dtype=int)
    for r in range(rgb.shape[0]):
        for k in range(rgb.shape[1]):
            c = tuple(int(v) for v in rgb[r, k])
            if c not in index:
                index[c] = len(palette)
                palette.append("#{:02x}{:02x}{:02x}".format(*c))
            grid[r, k] = index[c]
    return Pattern(grid, palette, name)


def to_image(p: Pattern) -> Image.Image:
    lut = np.array([p.rgb(i) for i in range(len(p.palette))], dtype=np.uint8)
    return Image.fromarray(lut[p.grid], "RGB")


# ---------------------------------------------------------------------------- files
def atomic_write(path: str | Path, write) -> Path:
    """Call ``write(tmp_path)`` then move the file into place (no half-written files)."""
    return _atomic_write(path, write)


def save_text(p: Pattern, path: str | Path) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(to_text(p)))


def save_png(p: Pattern, path: str | Path) -> Path:
    return atomic_write(path, lambda tmp: to_image(p).save(tmp, format="PNG"))


def load_pattern(
    spec: str | Path | Pattern,
    rows: int | None = None,
    knots: int | None = None,
    fit: str = "sample",
    palette: list[str] | None = None,
) -> Pattern:
    """A pattern from a built-in name, a ``.txt`` grid, a ``.png`` or a :class:`Pattern`.

    ``rows``/``knots`` size a built-in motif (default 4 × 6); a file or a given
    :class:`Pattern` has its own size, and a different ``rows``/``knots`` is refused.
    ``palette`` recolours the pattern: colour index ``i`` gets ``palette[i]``.
    """
    if isinstance(spec, Pattern):
        p = spec
    elif isinstance(spec, str) and spec in MOTIFS:
        p = builtin(spec, 4 if rows is None else rows, 6 if knots is None else knots, fit)
    else:
        path = Path(spec)
        if path.suffix.lower() not in (".txt", ".png"):
            raise PatternError(
                f"unknown pattern {str(spec)!r}: give a built-in ({sorted(MOTIFS)}) or a .txt / .png file"
            )
        if not path.is_file():
            raise PatternError(f"pattern file {str(path)!r} does not exist")
        if path.suffix.lower() == ".txt":
            p = parse_text(path.read_text(), path.name)
        else:
            if path.stat().st_size == 0:
                raise PatternError(f"{path.name}: the file is empty")
            try:
                with Image.open(path) as img:
                    p = from_image(img, path.name)
            except (OSError, SyntaxError) as e:
                raise PatternError(f"{path.name}: not a readable PNG ({e})") from None
    if not (isinstance(spec, str) and spec in MOTIFS):
        for what, want, have in (("rows", rows, p.rows), ("knots", knots, p.knots)):
            if want is not None and want != have:
                raise PatternError(
                    f"pattern {p.name!r} has {have} {what} but {what}={want} was asked; "
                    f"leave {what} unset or give {have}"
                )
    if palette is not None:
        pal = [DYES.get(c, c) for c in palette]
        if len(pal) < len(p.palette):
            raise PatternError(f"palette has {len(pal)} colours but pattern {p.name!r} uses {len(p.palette)}")
        p = Pattern(p.grid.copy(), pal, p.name)
    return p


# ---------------------------------------------------------------------------- carpet cells
def cell_ok(c: dict | None) -> bool:
    """A knotted cell counts for the pattern when verified, holding and in the target colour."""
    return bool(c is not None and c.get("verified") and c.get("holds") and c.get("color") == c.get("target_color"))


__all__ = [
    "DYES",
    "MOTIFS",
    "Pattern",
    "PatternError",
    "builtin",
    "cell_ok",
    "from_image",
    "load_pattern",
    "parse_text",
    "resample",
    "save_png",
    "save_text",
    "to_image",
    "to_text",
]
