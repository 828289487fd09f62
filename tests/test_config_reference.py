"""The configuration reference is generated from the configs, and every field it lists has a doc without history."""

from pathlib import Path

import pytest

from knotenv.cli import config_reference as ref
from knotenv.config import make_config
from knotenv.loom.config import LoomConfig
from knotenv.training.config import TrainConfig

TREES = {"knot env": make_config(), "training": TrainConfig(), "loom": LoomConfig()}


def test_the_configuration_reference_is_current():
    assert ref.DEFAULT_PATH == Path(__file__).parents[1] / "docs" / "reference" / "configuration.md"
    problem = ref.check(ref.DEFAULT_PATH)
    assert problem is None, problem


def test_the_staleness_check_fails_on_a_changed_page_and_names_the_command(tmp_path, capsys):
    page = tmp_path / "configuration.md"
    page.write_text(ref.render().replace("| `warp.tension` | `float` | 15 |", "| `warp.tension` | `float` | 16 |"))
    assert ref.main(["--check", str(page)]) == 1
    assert ref.COMMAND in capsys.readouterr().err
    assert "is missing" in ref.check(tmp_path / "absent.md")
    page.write_text(ref.render())
    assert ref.main(["--check", str(page)]) == 0


def test_the_reference_has_a_row_for_every_field_with_the_fast_value_where_it_differs():
    page = ref.render()
    for tree in TREES.values():
        for path, _ in ref.all_fields(tree):
            assert f"| `{path}` |" in page, path
    row = next(line for line in page.splitlines() if line.startswith("| `sim.timestep` | `float` | 0.000333333 |"))
    assert row.split(" | ")[3] == "0.001"  # the fast column
    row = next(line for line in page.splitlines() if line.startswith("| `warp.tension` |"))
    assert row.split(" | ")[3] == ""  # the same at fast: blank


@pytest.mark.parametrize("tree", sorted(TREES))
def test_every_field_has_a_doc_without_history(tree):
    bad = {
        path: problems
        for path, f in ref.all_fields(TREES[tree])
        if (problems := ref.doc_problems(f.metadata.get("doc", "")))
    }
    assert not bad, bad


@pytest.mark.parametrize(
    "doc",
    [
        "",
        "physics timestep, s; 0.25 ms until 2026-12",
        "the step was 0.25 ms until the hinge pairs came",
        "the step of " + "sess" + "ion 19",  # the word itself is never written
        "time constant, s (measured in the wrap phase)",
        "the knot check cadence of be53ae8",
        "caps that verified 197/200 at level 1",
        "tolerance taken after the third run",
    ],
)
def test_the_doc_check_refuses_an_empty_doc_or_history(doc):
    assert ref.doc_problems(doc)


@pytest.mark.parametrize(
    "doc",
    [
        "physics timestep, s: 2 x the 1/3000 s standard step, since the knot holds there",
        "speed of the dents from there on, until each stops on its weft, m/s",
    ],
)
def test_the_doc_check_accepts_a_doc_that_says_what_unit_and_why(doc):
    assert ref.doc_problems(doc) == []


@pytest.mark.parametrize(
    ("doc", "unit"),
    [
        ("PPP arm position gain, N/m", "N/m"),
        ("warp radius, m: cotton warp of about 1 mm diameter", "m"),
        ("rotor inertia on the yarn joints, kg·m²: calms squeezes", "kg·m²"),
        ("capsule links per target warp", ""),
        ("mass of the bar, kg (a design value), m", "kg"),
    ],
)
def test_the_unit_column_reads_the_first_unit_a_doc_names(doc, unit):
    assert ref.unit_of(doc) == unit
