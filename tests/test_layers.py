"""Imports point one way: a lower layer never imports a higher one, not even lazily inside a function."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
# layer -> packages/modules it must never import
FORBIDDEN = {
    # the pull test steps the simulator, so knots/ sits on sim/; catalog and topology are pure (config uses them)
    "knotenv/knots/catalog.py": ("knotenv.sim", "knotenv.envs", "knotenv.config", "knotenv.policies"),
    "knotenv/knots/topology.py": ("knotenv.",),
    "knotenv/knots": (
        "knotenv.envs",
        "knotenv.eval",
        "knotenv.bench",
        "knotenv.training",
        "knotenv.viz",
        "knotenv.loom",
        "knotenv.policies",
    ),
    "knotenv/sim": (
        "knotenv.envs",
        "knotenv.eval",
        "knotenv.bench",
        "knotenv.training",
        "knotenv.viz",
        "knotenv.policies",
    ),
    "knotenv/config.py": (
        "knotenv.sim",
        "knotenv.envs",
        "knotenv.eval",
        "knotenv.training",
        "knotenv.viz",
        "knotenv.policies",
    ),
    "knotenv/configtree.py": ("knotenv.",),
    "knotenv/envs": ("knotenv.eval", "knotenv.bench", "knotenv.training", "knotenv.viz", "knotenv.policies"),
    "knotenv/loom": (
        "knotenv.envs",
        "knotenv.eval",
        "knotenv.bench",
        "knotenv.training",
        "knotenv.viz",
        "knotenv.policies",
    ),
    "knotenv/policies": ("knotenv.eval", "knotenv.bench", "knotenv.training", "knotenv.viz"),
    "knotenv/eval": ("knotenv.bench", "knotenv.training"),
}


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def _files(layer: str):
    p = ROOT / layer
    return [p] if p.suffix == ".py" else sorted(p.rglob("*.py"))


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_no_upward_imports(layer):
    bad = [
        f"{f.relative_to(ROOT)} imports {mod}"
        for f in _files(layer)
        for mod in _imports(f)
        if any(mod == b.rstrip(".") or mod.startswith(b if b.endswith(".") else b + ".") for b in FORBIDDEN[layer])
    ]
    assert not bad, bad


def test_the_checker_sees_a_lazy_upward_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from knotenv.policies.scripted import X\n")
    assert "knotenv.policies.scripted" in list(_imports(f))
