"""The configuration reference, generated from the typed configs' ``F()`` metadata.

One table per config section of the knot env (the standard value, and the fast fidelity's where it differs), the
training config and the loom cycle: field, type, default, range or choices, unit and doc. The dataclasses are the
source of truth; docs/reference/configuration.md is this tool's output, and a test fails when it is stale.

    python -m knotenv.cli.config_reference > docs/reference/configuration.md
    python -m knotenv.cli.config_reference --check      # exit 1 if the file is stale
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Iterator
from pathlib import Path

from knotenv.config import ConfigError, make_config
from knotenv.loom.config import LoomConfig
from knotenv.training.config import TrainConfig

COMMAND = "python -m knotenv.cli.config_reference > docs/reference/configuration.md"
DEFAULT_PATH = Path(__file__).resolve().parents[2] / "docs" / "reference" / "configuration.md"

# Units a field doc may name, as "what, UNIT" (the first such clause is the unit column).
UNITS = (
    "kg·m²",
    "kg/m³",
    "kg/m",
    "kg",
    "N·m·s/rad",
    "N·m/rad",
    "N·m²",
    "N·m",
    "N·s/m",
    "N/m",
    "N",
    "m/s²",
    "m/s",
    "m",
    "rad/s²",
    "rad/s",
    "rad",
    "rev/s²",
    "rev/s",
    "deg",
    "degrees",
    "Hz",
    "1/s",
    "s",
    "pixels",
    "env steps",
)
_UNIT_RE = re.compile(r", (" + "|".join(re.escape(u) for u in UNITS) + r")(?=$|[\s:;,)(])")

# What a field doc must not hold: the history of its measurements belongs in the changelog and commit messages.
HISTORY = {
    "a work period": re.compile(r"\bsess(ion)s?\b", re.IGNORECASE),  # spelled so the word itself is not written
    "'until ...' of an old value": re.compile(
        r"\b(was|were|used)\b[^;:]{0,80}? until\b|\buntil (recently|now|then|v?\d)", re.IGNORECASE
    ),
    "'measured in ...'": re.compile(r"\bmeasured (in|at|on)\b", re.IGNORECASE),
    "a commit hash": re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b"),
    "a run's ordinal": re.compile(r"\b(first|second|third|fourth|fifth|last) (run|bench|round)\b", re.IGNORECASE),
    "an episode count": re.compile(r"\b\d+ ?/ ?\d{2,}\b(?! s\b)"),
}


@dataclasses.dataclass
class Row:
    path: str  # dotted, from the tree's root
    field: dataclasses.Field
    default: object
    fast: object = None  # knot env only: the fast fidelity's value where it differs


def sections(cfg, prefix: str = "") -> Iterator[tuple[str, object]]:
    """(dotted name, section) for every dataclass section of ``cfg``, nested ones (pixels.closeup) included."""
    for f in dataclasses.fields(cfg):
        sub = getattr(cfg, f.name)
        if dataclasses.is_dataclass(sub):
            name = f"{prefix}{f.name}"
            yield name, sub
            yield from sections(sub, f"{name}.")


def leaf_fields(section) -> list[dataclasses.Field]:
    """The fields of a section that hold values (not nested sections)."""
    return [f for f in dataclasses.fields(section) if not dataclasses.is_dataclass(getattr(section, f.name))]


def all_fields(cfg) -> Iterator[tuple[str, dataclasses.Field]]:
    """(dotted path, field) for every value field of a config tree."""
    for name, sec in sections(cfg):
        for f in leaf_fields(sec):
            yield f"{name}.{f.name}", f


def unit_of(doc: str) -> str:
    """The unit a doc names as ``what, UNIT``; '' for none (a count, a ratio, a switch)."""
    m = _UNIT_RE.search(doc)
    return m.group(1) if m else ""


def doc_problems(doc: str) -> list[str]:
    """Why a field doc is not acceptable: empty, or holding the history of measurements."""
    if not doc.strip():
        return ["no doc"]
    return [f"holds {what}: {m.group(0)!r}" for what, rx in HISTORY.items() if (m := rx.search(doc))]


def fmt(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, str):
        return f"`{value}`"
    if isinstance(value, (tuple, list)):
        return "(" + ", ".join(fmt(v).strip("`") if isinstance(v, str) else fmt(v) for v in value) + ")"
    return str(value)


def _checked(f: dataclasses.Field, path: str, default) -> str:
    """The rule of a field with its own check, in the words of the check's refusal of an empty value."""
    probe = () if isinstance(default, tuple) else ""
    try:
        f.metadata["check"](path, probe)
    except ConfigError as e:
        return re.sub(r"^\S+ (is not allowed; )?", "", str(e))
    except (TypeError, ValueError):  # a check that cannot word its rule for an empty value
        return ""
    return ""


def _range(f: dataclasses.Field, path: str = "", default=None) -> str:
    meta = f.metadata
    if meta.get("check") is not None:
        return _checked(f, path, default)
    if meta.get("choices") is not None:
        return " | ".join(f"`{c}`" for c in meta["choices"])
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is None and hi is None:
        return "(low, high), low < high" if f.name.endswith("_range") else ""
    return f"[{fmt(lo) if lo is not None else '-inf'}, {fmt(hi) if hi is not None else 'inf'}]"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _section_doc(section) -> str:
    doc = type(section).__doc__ or ""
    if doc.startswith(type(section).__name__ + "("):  # the dataclass's generated signature
        return ""
    return " ".join(doc.strip().split("\n\n")[0].split())


def _nested_docs(cfg, prefix: str = "") -> dict[str, str]:
    """The doc of the field that holds each nested section (``configtree.section``), by its dotted name."""
    out = {}
    for f in dataclasses.fields(cfg):
        sub = getattr(cfg, f.name)
        if dataclasses.is_dataclass(sub):
            name = f"{prefix}{f.name}"
            if doc := f.metadata.get("doc", ""):
                out[name] = doc
            out.update(_nested_docs(sub, f"{name}."))
    return out


def _table(tree: str, name: str, section, rows: list[Row], with_fast: bool, field_doc: str = "") -> list[str]:
    out = [f"### {tree} `{name}`", ""]
    for doc in (field_doc, _section_doc(section)):
        if doc:
            out += [doc, ""]
    head = ["field", "type", "default", *(["fast"] if with_fast else []), "range / choices", "unit", "doc"]
    out += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        doc = r.field.metadata.get("doc", "")
        cells = [f"`{r.path}`", f"`{r.field.type}`", fmt(r.default)]
        if with_fast:
            cells.append("" if r.fast is None else fmt(r.fast))
        cells += [_range(r.field, r.path, r.default), unit_of(doc), doc]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return out + [""]


def _tree(tree: str, cfg, fast=None) -> list[str]:
    out = []
    fast_sections = dict(sections(fast)) if fast is not None else {}
    nested_docs = _nested_docs(cfg)
    for name, sec in sections(cfg):
        rows = []
        for f in leaf_fields(sec):
            value = getattr(sec, f.name)
            other = getattr(fast_sections[name], f.name) if fast is not None else None
            rows.append(Row(f"{name}.{f.name}", f, value, other if other != value else None))
        out += _table(tree, name, sec, rows, with_fast=fast is not None, field_doc=nested_docs.get(name, ""))
    return out


def render() -> str:
    """The whole reference page, as markdown."""
    standard, fast = make_config(fidelity="standard"), make_config(fidelity="fast")
    lines = [
        "<!-- Generated from the F() metadata of the typed configs; do not edit. Regenerate with:",
        f"     {COMMAND} -->",
        "",
        "# Configuration reference",
        "",
        "Every field of the three config trees, generated from the typed dataclasses, which are the source of truth.",
        "A YAML file or `key=value` arguments only override them (`sim.timestep=5e-4`, `ppo.n_steps=256`); a value",
        "outside its range or choices is refused with the field and the range named. Units are SI. Fields whose doc",
        "says *crutch* are explained in [numerical crutches](../explanation/numerical-crutches.md), those that say",
        "*speed lever* in [speed levers](../explanation/speed-levers.md).",
        "",
        "## Knot env (`knotenv.config.KnotEnvConfig`)",
        "",
        "`make_config(config, fidelity)` and the env's `config=` and `fidelity=` arguments. *default* is the",
        "standard fidelity's value; *fast* gives the fast fidelity's (`knotenv.config.FAST_OVERRIDES`) where it",
        "differs.",
        "",
        *_tree("Knot env", standard, fast),
        "## Training (`knotenv.training.config.TrainConfig`)",
        "",
        "`python train.py --config configs/default.yaml [key=value ...]`. The section `env` holds dotted",
        "knot env overrides (`env.task.time_limit: 1.0`), applied on top of each fidelity.",
        "",
        *_tree("Training", TrainConfig()),
        "## Loom cycle (`knotenv.loom.config.LoomConfig`)",
        "",
        "The loom cycle env's `loom_config=` argument and `python -m knotenv.cli.weave --loom-config FILE`. Warp",
        "pitch and tension come from the knot env's `warp` section, so the knot and the loom always agree.",
        "",
        *_tree("Loom", LoomConfig()),
    ]
    return "\n".join(lines).rstrip() + "\n"


def check(path: Path) -> str | None:
    """None if ``path`` holds the current reference, else why not and the command that regenerates it."""
    want = render()
    have = path.read_text(encoding="utf-8") if path.is_file() else None
    if have == want:
        return None
    why = "is missing" if have is None else "is stale (a config field, default or doc changed)"
    return f"{path} {why}; regenerate it with: {COMMAND}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m knotenv.cli.config_reference", description=(__doc__ or "").split("\n\n")[0]
    )
    p.add_argument(
        "--check",
        nargs="?",
        const=str(DEFAULT_PATH),
        metavar="PATH",
        help="compare PATH (default docs/reference/configuration.md) with the configs; exit 1 if it is stale",
    )
    args = p.parse_args(argv)
    if args.check is not None:
        problem = check(Path(args.check))
        if problem:
            print(problem, file=sys.stderr)
            return 1
        print(f"{args.check} is current")
        return 0
    sys.stdout.write(render())
    return 0


__all__ = ["COMMAND", "all_fields", "check", "doc_problems", "render", "unit_of"]

if __name__ == "__main__":
    raise SystemExit(main())
