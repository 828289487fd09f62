"""pyproject.toml: every command-line script resolves, the licence is an SPDX string with its file, and
setuptools reads the file without a deprecation warning."""

from __future__ import annotations

import importlib
import tomllib
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SCRIPTS = PYPROJECT["project"]["scripts"]


def test_the_tools_have_scripts():
    assert set(SCRIPTS) >= {f"knotenv-{t}" for t in ("train", "eval", "weave", "bench", "demo", "render", "soak")}


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_each_script_names_a_main(name):
    module, attr = SCRIPTS[name].split(":")
    assert callable(getattr(importlib.import_module(module), attr)), SCRIPTS[name]


def test_licence_is_an_spdx_string_with_its_file():
    project = PYPROJECT["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "knotenv developers" in text


def _setuptools_warnings(path: Path) -> list[str]:
    setuptools = pytest.importorskip("setuptools")
    from setuptools.config.pyprojecttoml import apply_configuration

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        apply_configuration(setuptools.dist.Distribution(), str(path))
    return [f"{type(w.message).__name__}: {w.message}" for w in caught]


def test_setuptools_reads_it_without_a_deprecation_warning():
    assert _setuptools_warnings(ROOT / "pyproject.toml") == []


def test_the_check_sees_the_old_licence_table(tmp_path):
    """The table form (``license = { text = "MIT" }``) is what setuptools deprecates: the check above would fail."""
    (tmp_path / "knotenv").mkdir()
    (tmp_path / "knotenv" / "__init__.py").write_text("")
    text = (ROOT / "pyproject.toml").read_text()
    old = text.replace('license = "MIT"\nlicense-files = ["LICENSE"]\n', 'license = { text = "MIT" }\n')
    assert old != text
    (tmp_path / "pyproject.toml").write_text(old)
    (tmp_path / "README.md").write_text("")
    assert any("license" in w and "Deprecation" in w for w in _setuptools_warnings(tmp_path / "pyproject.toml"))
