"""The woven carpet out: the patch as woven beside its target pattern, as a picture."""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

from knotenv.loom.patterns import Pattern, PatternError, atomic_write, cell_ok


def render_carpet(grid, target: Pattern, cell: int = 32, gap: int = 24) -> Image.Image:
    """The woven patch (left) beside the target pattern (right).

    ``grid`` is ``info["carpet"]``: rows × knots of cell dicts (``color`` = the
    tube actually presented, -1 for none) or None (not knotted yet, drawn hatched).
    Failed knots (not verified or not holding) get a black X; a knot in the wrong
    colour gets a red frame with the target colour in its corner (a red bar: no pile).
    """
    rows, knots = target.rows, target.knots
    if len(grid) != rows or any(len(r) != knots for r in grid):
        raise PatternError(f"carpet grid must be {rows} × {knots} like the target pattern")
    label_h = 18
    w = max(2 * knots * cell + gap + 2 * 8, 420)
    h = rows * cell + label_h + 2 * 8 + 14
    img = Image.new("RGB", (w, h), (255, 255, 255))
    d = ImageDraw.Draw(img)
    x_woven, x_target, y0 = 8, 8 + knots * cell + gap, 8 + label_h
    d.text((x_woven, 6), "woven", fill=(0, 0, 0))
    d.text((x_target, 6), "target", fill=(0, 0, 0))
    for r in range(rows):
        for k in range(knots):
            y = y0 + r * cell
            tx = x_target + k * cell
            d.rectangle(
                [tx, y, tx + cell - 1, y + cell - 1], fill=target.rgb(int(target.grid[r, k])), outline=(120, 120, 120)
            )
            wx = x_woven + k * cell
            c = grid[r][k]
            box = [wx, y, wx + cell - 1, y + cell - 1]
            if c is None:
                d.rectangle(box, fill=(225, 225, 225), outline=(120, 120, 120))
                for s in range(0, 2 * cell, 6):
                    d.line(
                        [wx + max(0, s - cell), y + min(s, cell - 1), wx + min(s, cell - 1), y + max(0, s - cell)],
                        fill=(190, 190, 190),
                    )
                continue
            col = c.get("color")
            has_pile = col is not None and 0 <= int(col) < len(target.palette)
            fill = target.rgb(int(col)) if has_pile else (150, 150, 150)
            d.rectangle(box, fill=fill, outline=(120, 120, 120))
            if cell_ok(c):
                continue
            m = max(2, cell // 6)
            lw = max(2, cell // 8)
            if not (c.get("verified") and c.get("holds")):  # the knot failed: black X
                d.line([wx + m, y + m, wx + cell - 1 - m, y + cell - 1 - m], fill=(0, 0, 0), width=lw)
                d.line([wx + m, y + cell - 1 - m, wx + cell - 1 - m, y + m], fill=(0, 0, 0), width=lw)
            if col != c.get("target_color"):  # wrong colour (or no pile): red frame, the target colour inset
                d.rectangle(box, outline=WRONG_RGB, width=lw)
                q = cell // 3
                tgt = target.rgb(int(c["target_color"])) if c.get("target_color") is not None else (255, 255, 255)
                d.rectangle([wx + cell - 1 - q, y, wx + cell - 1, y + q], fill=tgt, outline=WRONG_RGB)
                if not has_pile:  # an empty handling: no pile at all
                    d.line([wx + m, y + cell // 2, wx + cell - 1 - m, y + cell // 2], fill=WRONG_RGB, width=lw)
    d.text((8, h - 12), "X = knot failed   red frame = wrong colour (corner: target; bar: no pile)", fill=(0, 0, 0))
    return img


WRONG_RGB = (220, 0, 0)


def save_image(img: Image.Image, path: str | Path) -> Path:
    fmt = (Path(path).suffix.lstrip(".") or "png").upper()
    fmt = "JPEG" if fmt == "JPG" else fmt
    return atomic_write(path, lambda tmp: img.save(tmp, format=fmt))


__all__ = ["WRONG_RGB", "render_carpet", "save_image"]
