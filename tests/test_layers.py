"""The import graph of knotenv/ and train.py has no cycle and no import from a lower layer into a higher one.

The graph is built from the AST of every module, so an import inside a function (a lazy import) or under
``TYPE_CHECKING`` counts like one at the top of the file. ``LAYERS`` below is the one table of layers;
``docs/explanation/architecture.md`` shows it and ``test_the_architecture_page_mirrors_layers`` keeps the two equal.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]

# Top to bottom. A module belongs to the entry whose name is its longest dotted prefix; it may import its own
# entry and every entry of the same or a lower layer, never one of a higher layer. Entries are also the units
# of the package-cycle check.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("tools", ("train", "knotenv.cli", "knotenv.bench", "knotenv.benchmark")),
    ("training", ("knotenv.training", "knotenv.learning", "knotenv.datasets")),
    ("distributed", ("knotenv.distributed",)),
    ("eval", ("knotenv.eval",)),
    ("policies", ("knotenv.policies", "knotenv.viz")),
    ("envs", ("knotenv.envs", "knotenv")),
    ("mechanisms", ("knotenv.loom", "knotenv.knots")),
    ("sim", ("knotenv.sim",)),
    (
        "base",
        (
            "knotenv.config",
            "knotenv.configtree",
            "knotenv.atomic",
            "knotenv.machine",
            "knotenv.knots.catalog",
            "knotenv.knots.stages",
            "knotenv.knots.topology",
        ),
    ),
)


# ---------------------------------------------------------------------------------------------- the graph
def module_files(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every module under ``root/knotenv`` and ``root/train.py``."""
    out = {}
    for f in sorted((root / "knotenv").rglob("*.py")):
        parts = list(f.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = f
    if (root / "train.py").is_file():
        out["train"] = root / "train.py"
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of ``name`` that is one of ``modules``."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Every module of ``modules`` that ``module`` imports anywhere in its file (functions included)."""
    is_package = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = module.split(".") if is_package else module.split(".")[:-1]
                package = package[: len(package) - (node.level - 1)]
                base = ".".join([*package, base] if base else package)
            # ``from pkg import sub`` imports the module pkg.sub where there is one, else names of pkg
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        out.update(t for t in (_resolve(n, modules) for n in names) if t is not None and t != module)
    return out


def import_graph(root: Path) -> dict[str, set[str]]:
    modules = module_files(root)
    return {m: imports_of(m, f, modules) for m, f in modules.items()}


def unit_of(module: str, layers=LAYERS) -> tuple[int, str]:
    """(layer index, entry) of a module: the entry that is its longest dotted prefix."""
    best = None
    for i, (_, entries) in enumerate(layers):
        for e in entries:
            covers = module == e or (module.startswith(e + ".") and e != "knotenv")  # knotenv: the __init__ alone
            if covers and (best is None or len(e) > len(best[1])):
                best = (i, e)
    if best is None:
        raise KeyError(f"{module} is in no layer of LAYERS; add its package to the table")
    return best


def upward_imports(graph: dict[str, set[str]], layers=LAYERS) -> list[str]:
    out = []
    for src, targets in sorted(graph.items()):
        (ls, _), names = unit_of(src, layers), [n for n, _ in layers]
        for dst in sorted(targets):
            ld, _ = unit_of(dst, layers)
            if ld < ls:
                out.append(f"{src} ({names[ls]}) imports {dst} ({names[ld]})")
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def package_graph(graph: dict[str, set[str]], layers=LAYERS) -> dict[str, set[str]]:
    """The graph between LAYERS entries (a module's entry: see :func:`unit_of`)."""
    out: dict[str, set[str]] = {}
    for src, targets in graph.items():
        u = unit_of(src, layers)[1]
        out.setdefault(u, set()).update(t for t in (unit_of(d, layers)[1] for d in targets) if t != u)
    return out


# ---------------------------------------------------------------------------------------------- the rules
@pytest.fixture(scope="module")
def graph():
    return import_graph(ROOT)


def test_every_module_has_a_layer(graph):
    for m in graph:
        unit_of(m)


def test_no_upward_imports(graph):
    bad = upward_imports(graph)
    assert not bad, "\n".join(bad)


def test_no_module_cycle(graph):
    assert cycles(graph) == []


def test_no_package_cycle(graph):
    assert cycles(package_graph(graph)) == []


def test_the_architecture_page_mirrors_layers():
    """docs/explanation/architecture.md's layer table names the same entries, in the same order, as LAYERS."""
    text = (ROOT / "docs/explanation/architecture.md").read_text()
    rows = [line for line in text.splitlines() if re.match(r"\|\s*\d+\s*\|", line)]
    table = [tuple(re.findall(r"`([\w.]+)`", row.split("|")[3])) for row in rows]
    assert table == [entries for _, entries in LAYERS]


MAX_ROOT_MODULES = 8  # the package root holds plumbing only: the tools live in knotenv/cli, the rest in packages
MAX_LINES = 400  # a product file does one job


def test_the_package_root_stays_small():
    root = sorted(p.name for p in (ROOT / "knotenv").glob("*.py"))
    assert len(root) <= MAX_ROOT_MODULES, root


def test_no_product_file_is_over_400_lines():
    long = {
        str(f.relative_to(ROOT)): n
        for f in module_files(ROOT).values()
        if (n := len(f.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}, f"split these into files of one job each: {long}"


# ------------------------------------------------------------------------------- the checker can fail
def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for d in {p.parent for p in tmp_path.rglob("*.py")}:
        (d / "__init__.py").touch()
    return tmp_path


def test_the_checker_finds_a_lazy_upward_import(tmp_path):
    root = _tree(
        tmp_path,
        {
            "knotenv/sim/scene.py": "def build():\n    from knotenv.envs import knot\n    return knot\n",
            "knotenv/envs/knot.py": "from knotenv.sim import scene\n",
        },
    )
    bad = upward_imports(import_graph(root))
    assert bad == ["knotenv.sim.scene (sim) imports knotenv.envs.knot (envs)"]


def test_the_checker_finds_a_relative_upward_import(tmp_path):
    root = _tree(tmp_path, {"knotenv/envs/knot.py": "def f():\n    from ..policies.scripted import X\n"})
    (root / "knotenv/policies/scripted.py").parent.mkdir(parents=True, exist_ok=True)
    (root / "knotenv/policies/scripted.py").write_text("X = 1\n")
    assert upward_imports(import_graph(root)) == [
        "knotenv.envs.knot (envs) imports knotenv.policies.scripted (policies)"
    ]


def test_the_checker_finds_a_planted_cycle(tmp_path):
    root = _tree(
        tmp_path,
        {
            "knotenv/eval/harness.py": "from knotenv.eval import episode\n",
            "knotenv/eval/episode.py": "def f():\n    import knotenv.eval.harness\n",
            "knotenv/training/a.py": "from knotenv.learning import b\n",
            "knotenv/learning/b.py": "def f():\n    from knotenv.training.c import x\n",
            "knotenv/training/c.py": "x = 1\n",
        },
    )
    g = import_graph(root)
    assert cycles(g) == [["knotenv.eval.episode", "knotenv.eval.harness"]]
    assert cycles(package_graph(g)) == [["knotenv.learning", "knotenv.training"]]  # one layer: a package cycle
    assert upward_imports(g) == []


def test_the_checker_refuses_a_module_outside_the_table(tmp_path):
    with pytest.raises(KeyError, match="nowhere"):
        unit_of("nowhere.else")
