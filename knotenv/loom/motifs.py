"""The built-in carpet motifs and their natural dyes (thesis §5.2 and Tables 5.1–5.3): data only.

Each motif is drawn one string per row, one character per knot; :data:`LEGEND` names the dye of each
character. :func:`knotenv.loom.patterns.builtin` turns a motif into a :class:`~knotenv.loom.patterns.Pattern`.
"""

from __future__ import annotations

# Natural dyes of thesis §5.2 (plus undyed wool and a green overdye).
DYES = {
    "ivory": "#f2ead3",  # undyed wool
    "madder": "#b22222",  # madder red
    "woad": "#2f4f8f",  # woad blue
    "chamomile": "#e3b23c",  # ox-eye chamomile yellow
    "walnut": "#5c4033",  # walnut brown
    "green": "#3d6b45",  # woad over chamomile
}

LEGEND = {".": "ivory", "R": "madder", "B": "woad", "Y": "chamomile", "W": "walnut", "G": "green"}

# Base motifs, after thesis Tables 5.1–5.3 (symbols drawn on the knot grid).
MOTIFS: dict[str, tuple[str, ...]] = {
    "star": (  # Star: happiness and eternity (Table 5.3); an eight-pointed star
        "...R...",
        ".R.R.R.",
        "..RYR..",
        "RRYBYRR",
        "..RYR..",
        ".R.R.R.",
        "...R...",
    ),
    "eye": (  # Eye: protection against the evil eye (Table 5.3); a diamond with a pupil
        "...W...",
        "..WBW..",
        ".WB.BW.",
        "WB.R.BW",
        ".WB.BW.",
        "..WBW..",
        "...W...",
    ),
    "rams_horn": (  # Ram's horn: fertility (Table 5.1); two horns curling out from a stem
        "RR...RR",
        "R.R.R.R",
        "RR.R.RR",
        "...R...",
        "...R...",
        "..WWW..",
    ),
    "tree_of_life": (  # Tree of life: immortality (Table 5.2); stepped crown on a trunk
        "...G...",
        "..GGG..",
        ".GGYGG.",
        "GGGGGGG",
        "..GWG..",
        "...W...",
        "..WWW..",
    ),
    "hook": (  # Hook: protection against the evil eye (Table 5.3); a row of S-hooks
        "BB.BB.",
        ".B..B.",
        "BB.BB.",
        "B..B..",
        "BB.BB.",
    ),
    "chest": (  # Chest: trousseau and marriage (Table 5.3); a framed box
        "WWWWWWW",
        "W.....W",
        "W.RYR.W",
        "W.YRY.W",
        "W.RYR.W",
        "W.....W",
        "WWWWWWW",
    ),
}


__all__ = ["DYES", "LEGEND", "MOTIFS"]
