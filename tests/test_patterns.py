"""Pattern readers and writers (text grid, PNG, built-ins), refusals, and the carpet picture."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from knotenv.loom.patterns import (
    MOTIFS,
    Pattern,
    PatternError,
    builtin,
    from_image,
    load_pattern,
    parse_text,
    resample,
    save_png,
    save_text,
    to_text,
)
from knotenv.loom.render import render_carpet, save_image


def _pattern():
    return Pattern(np.array([[0, 1, 2], [2, 1, 0]]), ["#b22222", "#2f4f8f", "#f2ead3"], "t")


def test_text_round_trip(tmp_path):
    p = _pattern()
    path = save_text(p, tmp_path / "p.txt")
    q = load_pattern(path)
    assert np.array_equal(q.grid, p.grid) and q.palette == p.palette


def test_png_round_trip(tmp_path):
    p = _pattern()
    q = load_pattern(save_png(p, tmp_path / "p.png"))
    assert np.array_equal(q.grid, p.grid) and q.palette == p.palette
    with Image.open(tmp_path / "p.png") as img:
        assert img.size == (p.knots, p.rows)  # one pixel per knot


@pytest.mark.parametrize("name", sorted(MOTIFS))
def test_builtins_any_size_and_round_trip(name, tmp_path):
    for rows, knots in ((1, 2), (4, 6), (9, 13)):
        p = builtin(name, rows, knots)
        assert p.grid.shape == (rows, knots)
        assert set(np.unique(p.grid)) <= set(range(len(p.palette)))
        q = parse_text(to_text(p))
        assert np.array_equal(q.grid, p.grid) and q.palette == p.palette


def test_builtin_at_its_own_size_is_the_motif():
    p = builtin("star")
    r0, k0 = len(MOTIFS["star"]), len(MOTIFS["star"][0])
    assert p.grid.shape == (r0, k0)
    # the ground character '.' maps to one colour everywhere it appears
    chars = np.array([list(line) for line in MOTIFS["star"]])
    ground = np.unique(p.grid[chars == "."])
    assert len(ground) == 1 and not np.any(p.grid[chars != "."] == ground[0])


def test_tile_repeats_the_motif():
    g = np.arange(6).reshape(2, 3)
    t = resample(g, 5, 7, fit="tile")
    assert np.array_equal(t[2:4, 3:6], g) and np.array_equal(t[4, :3], g[0])


def test_sample_keeps_thin_lines():
    g = np.zeros((8, 8), dtype=int)
    g[2, :] = 1  # a one-cell line: half of each sampled cell in rows 2-3
    s = resample(g, 4, 4, fit="sample", ground=0)
    assert np.array_equal(s[1], [1, 1, 1, 1]) and not s[[0, 2, 3]].any()
    plain = resample(g, 4, 4, fit="sample", ground=None)  # without the ground weight it is a tie: ground wins
    assert not plain.any()


def test_an_empty_text_file_is_refused(tmp_path):
    (tmp_path / "empty.txt").write_text("# palette: R=#ff0000\n\n")
    with pytest.raises(PatternError, match="empty"):
        load_pattern(tmp_path / "empty.txt")


@pytest.mark.parametrize(
    "text,match",
    [
        ("# palette: R=#ff0000 .=#ffffff\nR.X\n", r"unknown colour character 'X'"),
        ("RR\n", "no '# palette"),
        ("# palette: R=#ff0000\nRR\nR\n", "wide"),
        ("# palette: R=red\nR\n", "#rrggbb"),
    ],
)
def test_text_refusals(text, match):
    with pytest.raises(PatternError, match=match):
        parse_text(text)


def test_png_refusals(tmp_path):
    (tmp_path / "zero.png").write_bytes(b"")
    with pytest.raises(PatternError, match="empty"):
        load_pattern(tmp_path / "zero.png")
    img = Image.new("RGBA", (2, 1), (255, 0, 0, 255))
    img.putpixel((1, 0), (0, 0, 0, 0))
    with pytest.raises(PatternError, match="transparent"):
        from_image(img)


def test_too_many_colours_and_too_wide():
    p = Pattern(np.arange(7).reshape(1, 7), [f"#0000{i:02x}" for i in range(7)], "seven")
    with pytest.raises(PatternError, match="palette_size=6"):
        p.check_fits(palette_size=6)
    with pytest.raises(PatternError, match="at most 3 knots"):
        p.check_fits(palette_size=8, max_knots=3)


def test_unknown_and_missing_patterns(tmp_path):
    with pytest.raises(PatternError, match="unknown"):
        load_pattern("no_such_motif")
    with pytest.raises(PatternError, match="does not exist"):
        load_pattern(tmp_path / "missing.png")
    path = save_text(_pattern(), tmp_path / "p.txt")
    with pytest.raises(PatternError, match="knots=5"):
        load_pattern(path, knots=5)


def test_palette_recolours():
    p = load_pattern("star", 2, 2, palette=["madder", "#000000", "#ffffff"])
    assert p.palette[0] == "#b22222" and p.grid.shape == (2, 2)
    with pytest.raises(PatternError, match="palette has 1"):
        load_pattern("star", 4, 6, palette=["#000000"])


def test_render_carpet_marks_failures(tmp_path):
    p = _pattern()
    ok = {"class": "symmetric", "color": 0, "target_color": 0, "holds": True, "verified": True, "time": 1.0}
    bad = dict(ok, holds=False, verified=False)
    grid = [[ok, bad, None], [None, None, None]]
    img = render_carpet(grid, p, cell=20)
    a = np.asarray(img)
    # woven cell (0,0): its yarn colour at the centre; failed cell (0,1): black X through the centre
    y, x0 = 8 + 18 + 10, 8 + 10
    assert tuple(a[y, x0]) == p.rgb(0)
    assert tuple(a[y, x0 + 20]) == (0, 0, 0)
    out = save_image(img, tmp_path / "c.png")
    assert out.is_file() and not list(tmp_path.glob(".c.*"))
    with pytest.raises(PatternError, match="2 × 3"):
        render_carpet([[ok]], p)
