"""The knot catalog: one :class:`KnotSpec` per knot, the single home of everything that names a knot.

Env ids, scripted-policy names, the residual base policies, the loom's knot choice and the
classifier's crossing words are all derived from the entries here. A new knot on the target
warp pair is one :func:`add` call (``knotenv.register_knot`` also registers its env id) plus
one plan file: a :class:`policies.scripted.ScriptedKnotPolicy` subclass named by ``plan``.
This module is pure data on top of :mod:`knotenv.knots.topology`; it never imports the plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from knotenv.knots.topology import Crossing, mirror_word, parse_word, reverse_word

NONE = "none"  # the class of anything that is no catalogued knot
HOLD_TESTS = ("bare", "woven")  # the hold tests a knot's success may use (knotenv.knots.hold_tests)


@dataclass(frozen=True)
class KnotSpec:
    """One knot.

    ``words`` are its reduced crossing words read from tail 0 (see :mod:`knotenv.knots.topology`);
    reading the yarn the other way (the reversed word) always counts as the same knot, and
    with ``mirrored`` so does the mirror image. ``tails_between`` is the tail rule: how many
    tails come out between the target warps. ``plan`` is ``"module:Class"`` of its scripted
    plan, resolved by the policy layer. ``hold_test`` names the hold test its success uses
    (:mod:`knotenv.knots.hold_tests`): ``"bare"``, the pulls alone, or ``"woven"``, the next weft beaten over the
    knot first, the way a carpet holds a knot whose open side nothing else covers.
    """

    name: str
    title: str
    env_id: str
    words: tuple[str, ...]
    tails_between: int
    plan: str
    mirrored: bool = False
    warps: int = 2
    source: str = ""
    hold_test: str = "bare"
    aliases: tuple[str, ...] = ()  # other names it goes by (command lines accept them: :func:`resolve`)

    def __post_init__(self):
        if not self.name or not self.name.isidentifier() or self.name == NONE:
            raise ValueError(f"knot name {self.name!r} must be an identifier other than {NONE!r}")
        if self.warps != 2:
            raise ValueError(f"knot {self.name!r}: warps={self.warps}; the scene ties knots on 2 target warps only")
        if not 0 <= self.tails_between <= 2:
            raise ValueError(f"knot {self.name!r}: tails_between={self.tails_between} must be 0, 1 or 2")
        if self.hold_test not in HOLD_TESTS:
            raise ValueError(f"knot {self.name!r}: hold_test={self.hold_test!r} must be one of {list(HOLD_TESTS)}")
        if ":" not in self.plan:
            raise ValueError(f"knot {self.name!r}: plan={self.plan!r} must look like 'module:Class'")
        for w in self.words:
            parse_word(w)  # raises on a malformed word

    @property
    def policy_name(self) -> str:
        """Name of its scripted policy in the harness and the training configs."""
        return f"scripted-{self.name}"

    @cached_property
    def word_set(self) -> frozenset[tuple[Crossing, ...]]:
        """Every crossing word that counts as this knot (reversed and, if ``mirrored``, mirrored)."""
        out = set()
        for text in self.words:
            w = parse_word(text)
            for v in (w, mirror_word(w)) if self.mirrored else (w,):
                out.add(tuple(v))
                out.add(tuple(reverse_word(v)))
        return frozenset(out)


_CATALOG: dict[str, KnotSpec] = {}


def add(spec: KnotSpec) -> KnotSpec:
    """Put a knot in the catalog (a name or env id already taken by another knot is refused)."""
    for other in _CATALOG.values():
        if other.name != spec.name and other.env_id == spec.env_id:
            raise ValueError(f"env id {spec.env_id!r} is already taken by knot {other.name!r}")
        if other.name != spec.name and other.word_set & spec.word_set:
            raise ValueError(f"knot {spec.name!r} shares a crossing word with knot {other.name!r}")
    if spec.name in _CATALOG and _CATALOG[spec.name] != spec:
        raise ValueError(f"knot {spec.name!r} is already in the catalog with another definition")
    _CATALOG[spec.name] = spec
    return spec


def remove(name: str) -> None:
    """Take a knot out of the catalog (for throw-away knots in tests)."""
    _CATALOG.pop(name, None)


def get(name: str) -> KnotSpec:
    if name not in _CATALOG:
        raise ValueError(f"knot {name!r} is not in the catalog; choose one of {names()}")
    return _CATALOG[name]


def names() -> list[str]:
    return list(_CATALOG)


def aliases() -> dict[str, str]:
    """Every alias of a catalogued knot -> its name (e.g. ``persian`` -> ``asymmetric``)."""
    return {a: s.name for s in _CATALOG.values() for a in s.aliases}


def resolve(name: str) -> str:
    """A knot's name from its name or one of its aliases (ValueError naming both lists otherwise)."""
    if name in _CATALOG:
        return name
    if name in aliases():
        return aliases()[name]
    raise ValueError(f"knot {name!r} is not in the catalog; choose one of {names()} or an alias {sorted(aliases())}")


def specs() -> list[KnotSpec]:
    return list(_CATALOG.values())


def by_policy_name(policy: str) -> KnotSpec | None:
    for s in _CATALOG.values():
        if s.policy_name == policy:
            return s
    return None


def class_of(word, n_tails_between: int) -> str:
    """The catalogued knot whose words include ``word`` and whose tail rule holds, else ``"none"``."""
    key = tuple(word)
    for s in _CATALOG.values():
        if key in s.word_set and n_tails_between == s.tails_between:
            return s.name
    return NONE


# ---------------------------------------------------------------------- the built-in knots
add(
    KnotSpec(
        name="symmetric",
        title="symmetric (Turkish, Ghiordes) knot",
        env_id="knotenv/SymmetricKnot-v0",
        words=("L-under←, L-over→, R-over→, R-under←",),
        tails_between=2,
        plan="knotenv.policies.scripted:SymmetricKnotPolicy",
        source="thesis §1, Fig. 1.2 (Ghordes, symmetrical or double knot)",
        aliases=("turkish", "ghiordes"),
    )
)
add(
    KnotSpec(
        name="asymmetric",
        title="asymmetric (Persian, Senneh) knot",
        env_id="knotenv/AsymmetricKnot-v0",
        words=("L-under←, L-over→, R-under→",),
        tails_between=1,
        mirrored=True,
        plan="knotenv.policies.scripted:AsymmetricKnotPolicy",
        source="thesis §1, Fig. 1.2 (Persian, non-symmetrical or single knot)",
        # its half turn round the open side's warp is held by the next weft, beaten down over it (issue 39)
        hold_test="woven",
        aliases=("persian", "senneh"),
    )
)
