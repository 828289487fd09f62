"""The task ladder: each catalogued knot's stages as sub-tasks, each with a success predicate.

A knot's stages come from its catalog entry (:class:`~knotenv.knots.catalog.KnotSpec`), never from a list
written per knot:

1. one stage per target warp the knot's crossing word uses, in the order of the word: ``wrap_<n>`` for a warp
   the word crosses twice (the yarn goes once round it: under, then over), ``pass_<n>`` for a warp it crosses
   once (the yarn passes behind or in front of it). ``<n>`` is ``first`` or ``second``: how many warps are done.
   The symmetric knot gives ``wrap_first, wrap_second``, the Persian knot ``wrap_first, pass_second``;
2. ``tails_out``: the whole crossing word and the knot's tail rule (``tails_between``): the yarn is the knot;
3. ``tight``: and its largest yarn–warp gap at the crossings is at most ``task.max_gap``;
4. ``seated``: and it sits within ``task.seated_height`` of the fell;
5. ``holds``: the env verified it (right class, tight, seated, held its pull test with the weaver clear).

Each predicate includes the ones before it, so the stages reached form a prefix and "the highest stage reached"
is well defined. The knot's words are read in every orientation the catalog accepts (reversed, and mirrored
for a mirrored knot). A wrapped warp is done when the yarn winds at least :data:`WRAP_TURNS` turns round it in
the sense its crossings give (:func:`half_turn`); the crossing word itself shows the wrap only once the tails come
out of the knot (it reads the yarn between the tails' exits), so the winding, its geometry, judges the first
rungs. A passed warp is done when the observed word's crossings on it are exactly the knot's. The presented
pile, an inverted U in front of the pair, winds about a quarter turn round each warp, and carrying its legs back
through the outer gaps about three quarters, so no warp is done before a finger carries its end round it.

Pure: reads a knot state (any object with :class:`~knotenv.knots.state.KnotState`'s ``knot_class``, ``word``,
``wraps`` and ``height``) and a catalog entry; it imports only the catalog and the topology, so the config can
check stage names with it (the base layer); no simulator, no env.
"""

from __future__ import annotations

import functools

from knotenv.knots import catalog
from knotenv.knots.catalog import KnotSpec
from knotenv.knots.topology import parse_word

WRAP_TURNS = 0.8  # turns: a wrap. The presented pile winds ~0.25 and carrying the legs back through the outer gaps
# at most 0.77 (not yet a wrap); a finger carrying its end round the warp passes 0.8 some 4-6 env steps before the
# knot's word is complete and ends at 1.04-1.26 (scripted, level 1, fast, seeds 10000-10009)
ORDINALS = ("first", "second")
FINAL_STAGES = ("tails_out", "tight", "seated", "holds")
HOLDS = "holds"  # the last stage of every knot: the verified knot (the env's success)


@functools.cache
def _warp_plans(spec: KnotSpec) -> tuple[tuple[str, int], ...]:
    """(warp, crossings) for each warp of the knot's first word, the wrapped warps (most crossings) first."""
    counts: dict[str, int] = {}
    for c in parse_word(spec.words[0]):
        counts[c.warp] = counts.get(c.warp, 0) + 1
    return tuple(sorted(counts.items(), key=lambda kv: -kv[1]))  # (stable: the word's order among equals)


def stage_names(spec: KnotSpec | str) -> tuple[str, ...]:
    """The knot's stages, first to last (the last is always ``"holds"``)."""
    return _stage_names(catalog.get(spec) if isinstance(spec, str) else spec)


@functools.cache
def _stage_names(spec: KnotSpec) -> tuple[str, ...]:
    warp_stages = tuple(f"{'wrap' if n >= 2 else 'pass'}_{ORDINALS[i]}" for i, (_, n) in enumerate(_warp_plans(spec)))
    return warp_stages + FINAL_STAGES


def all_stage_names() -> tuple[str, ...]:
    """Every stage name of every catalogued knot (what ``task.goal_stage`` may name), in ladder order."""
    out: list[str] = []
    for s in catalog.specs():
        out += [n for n in stage_names(s) if n not in out]
    return tuple(out)


def stage_index(spec: KnotSpec | str, stage: str | int) -> int:
    """The 0-based index of ``stage`` (a name or an index) in the knot's ladder; ValueError naming the choices."""
    names = stage_names(spec)
    if isinstance(stage, (int,)) and not isinstance(stage, bool):
        if not 0 <= stage < len(names):
            raise ValueError(f"stage {stage} is out of range; allowed [0, {len(names) - 1}] ({', '.join(names)})")
        return int(stage)
    if stage not in names:
        raise ValueError(f"stage {stage!r} is not a stage of this knot; choose one of {list(names)}")
    return names.index(stage)


@functools.cache
def _word_sets(spec: KnotSpec) -> tuple[dict[str, tuple[str, ...]], ...]:
    """For each accepted word of the knot: warp -> that word's crossings on it (as strings, in order)."""
    out = []
    for w in spec.word_set:
        per: dict[str, list[str]] = {"L": [], "R": []}
        for c in w:
            per[c.warp].append(str(c))
        out.append({k: tuple(v) for k, v in per.items()})
    return tuple(out)


def half_turn(crossing: str) -> float:
    """The signed turns one crossing adds round its warp: +0.5 for ``under←`` and ``over→`` (counter-clockwise
    seen from +z, the sign of :func:`~knotenv.knots.topology.winding_turns`), -0.5 for ``under→`` and ``over←``."""
    ccw = ("under" in crossing) == crossing.endswith("←")
    return 0.5 if ccw else -0.5


def warps_done(spec: KnotSpec, word, wraps) -> int:
    """How many of the knot's warps the yarn has done (0, 1 or 2): the best over the accepted orientations.

    A warp the knot wraps is done when the yarn winds round it at least :data:`WRAP_TURNS` turns in the
    orientation's sense (the geometry: the crossing word sees a wrap only once the tails come out of the knot);
    a warp the knot passes once is done when the observed word's crossings on it are the knot's. The wrapped warps
    count in any order; the passed one only after them.
    """
    turns = (float(wraps[0]), float(wraps[1]))
    best = 0
    for groups in _plans(spec, tuple(map(str, word))):
        n = 0
        for group in groups:
            hits = 0
            for warp, sense, word_ok in group:
                if sense == 0.0:  # a pass: the word decides
                    hits += word_ok
                else:
                    t = turns[warp]
                    hits += sense * t > 0 and abs(t) >= WRAP_TURNS
            n += hits
            if hits < len(group):
                break
        best = max(best, n)
    return best


@functools.lru_cache(maxsize=4096)
def _plans(spec: KnotSpec, word: tuple[str, ...]):
    """For each accepted orientation of the knot: its warp groups (most crossings first), each warp as
    (index 0/1, the wrap's sense or 0.0 for a pass, whether ``word``'s crossings on it are the knot's). The word
    changes rarely, the wraps every step: this caches the word's part."""
    observed: dict[str, tuple[str, ...]] = {w: tuple(c for c in word if c[0] == w) for w in ("L", "R")}
    out = []
    for per in _word_sets(spec):
        groups = []
        for group in _groups(per):
            groups.append(
                tuple(
                    (
                        0 if w == "L" else 1,
                        (1.0 if sum(map(half_turn, per[w])) > 0 else -1.0) if len(per[w]) >= 2 else 0.0,
                        observed[w] == per[w],
                    )
                    for w in group
                )
            )
        out.append(tuple(groups))
    return tuple(out)


def _groups(per: dict[str, tuple[str, ...]]) -> list[list[str]]:
    """The warps of one oriented word grouped by how often it crosses them, most first."""
    counts = sorted({len(v) for v in per.values() if v}, reverse=True)
    return [[w for w in ("L", "R") if per[w] and len(per[w]) == n] for n in counts]


def predicates(
    spec: KnotSpec,
    knot,
    *,
    gap: float | None,
    max_gap: float,
    seated_height: float,
    verified: bool,
) -> dict[str, bool]:
    """Each stage's predicate now (name -> bool, in ladder order).

    ``knot``: the knot state (class, reduced word, wraps, height); ``gap``: its largest yarn–warp gap at the
    crossings, m (None or NaN: no gap to judge); ``verified``: the env's verdict on the pull test (only true on
    the step the knot verified). A verified knot passes every stage.
    """
    names = stage_names(spec)
    n_warps = len(names) - len(FINAL_STAGES)
    done = warps_done(spec, knot.word, knot.wraps)
    out: dict[str, bool] = {}
    ok = True
    for i, name in enumerate(names[:n_warps]):
        ok = ok and done >= i + 1
        out[name] = ok
    ok = ok and knot.knot_class == spec.name
    out["tails_out"] = ok
    ok = ok and gap is not None and gap == gap and gap <= max_gap
    out["tight"] = ok
    ok = ok and knot.height < seated_height
    out["seated"] = ok
    out[HOLDS] = bool(verified)
    if verified:
        out = dict.fromkeys(out, True)
    return out


def highest(preds: dict[str, bool]) -> int:
    """How many stages, from the first, hold in ``preds`` (0: none)."""
    n = 0
    for v in preds.values():
        if not v:
            break
        n += 1
    return n


def stage_label(spec: KnotSpec, reached: int) -> str:
    """The name of the highest stage reached (``reached`` stages from the first), ``"none"`` for 0."""
    return "none" if reached == 0 else stage_names(spec)[reached - 1]


__all__ = [
    "half_turn",
    "FINAL_STAGES",
    "HOLDS",
    "WRAP_TURNS",
    "all_stage_names",
    "highest",
    "predicates",
    "stage_index",
    "stage_label",
    "stage_names",
    "warps_done",
]
