"""The documentation as a product: the tracked files never use a word that only the project's making history
explains, the README is one a user reads top to bottom, and every link resolves.

Each check is a function over a folder, so the tests below run it on the repository and, with a planted fault, on a
temporary copy, which shows that it fails when it should.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The banned word, spelt so that this file does not contain it. Letters only count as word characters here, so
# identifiers such as ``<word>_dir`` match too; the plural matches as well.
_WORD = "se" + "ssion"
BANNED = re.compile(rf"(?<![A-Za-z]){_WORD}s?(?![A-Za-z])", re.IGNORECASE)

# A library's own term: {path relative to the repository: {the whole line, stripped}}.
ALLOWED: dict[str, set[str]] = {
    # subprocess.Popen's keyword that starts the Rerun server in a new process group (setsid)
    "knotenv/viz/serve.py": {f"start_new_{_WORD}=detach,"},
}

INSTALL_COMMANDS = (
    'pip install -e ".[dev]" && python train.py --config configs/default.yaml',
    'pip install -e ".[dev]" && MUJOCO_GL=egl python -m pytest -m "not slow" -q',
)
README_LINES = (150, 220)


# ---------------------------------------------------------------------------------------------- the checkers
def tracked_files(root: Path) -> list[Path]:
    """The files git tracks under ``root`` that exist in the working tree."""
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True).stdout
    paths = (root / p for p in out.decode().split("\0") if p)
    return [p for p in paths if p.is_file()]


def banned_word_hits(root: Path, files: list[Path], allowed: dict[str, set[str]]) -> list[str]:
    """``path:line: text`` for every line of a text file that holds the banned word and is not allow-listed."""
    hits = []
    for path in files:
        data = path.read_bytes()
        if b"\0" in data:  # binary: pictures, arrays, archives
            continue
        rel = path.relative_to(root).as_posix()
        for n, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
            if BANNED.search(line) and line.strip() not in allowed.get(rel, set()):
                hits.append(f"{rel}:{n}: {line.strip()[:120]}")
    return hits


def readme_problems(readme: Path) -> list[str]:
    """What keeps ``readme`` from being the README: its length, and the install section's first two commands."""
    text = readme.read_text()
    problems = []
    n = len(text.splitlines())
    lo, hi = README_LINES
    if not lo <= n <= hi:
        problems.append(f"{readme.name} has {n} lines; it must have {lo}-{hi}")
    sections = re.findall(r"^## (.+)$", text, flags=re.MULTILINE)
    if not sections or sections[0].strip() != "Install":
        problems.append(f"the first section must be 'Install', not {sections[:1]}")
        return problems
    install = text.split("\n## Install", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```[a-z]*\n(.*?)```", install, flags=re.DOTALL)
    commands = [] if block is None else [c.strip() for c in block.group(1).splitlines()]
    commands = [c for c in commands if c and not c.startswith("#")]
    if tuple(commands[:2]) != INSTALL_COMMANDS:
        problems.append(f"the install section must start with {list(INSTALL_COMMANDS)}, found {commands[:2]}")
    return problems


_FENCE = re.compile(r"^\s*(```|~~~).*?^\s*\1", flags=re.DOTALL | re.MULTILINE)
_INLINE_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)  # http:, https:, mailto:, ...


def markdown_files(root: Path) -> list[Path]:
    """README.md and every Markdown file under docs/."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def broken_links(root: Path, files: list[Path]) -> list[str]:
    """``file: target`` for every relative link or image that names no existing file, or one outside ``root``."""
    bad = []
    for md in files:
        text = _INLINE_CODE.sub("", _FENCE.sub("", md.read_text()))
        for target in _LINK.findall(text):
            if target.startswith("#") or _EXTERNAL.match(target):
                continue
            path = target.split("#", 1)[0].split("?", 1)[0]
            resolved = (md.parent / path).resolve()
            rel = md.relative_to(root).as_posix()
            if not resolved.is_relative_to(root.resolve()):
                bad.append(f"{rel}: {target} (outside the repository)")
            elif not resolved.exists():
                bad.append(f"{rel}: {target}")
    return bad


_DOC_PATH = re.compile(r"(?<![\w./-])docs/[\w./-]*?[\w-]+\.(?:md|png)(?![\w])")
HISTORY = {"CHANGELOG.md"}  # it may name pages as they were


def missing_doc_pages(root: Path, files: list[Path]) -> list[str]:
    """``path:line: docs/...`` for every docs page or picture a tracked text file names that does not exist."""
    bad = []
    for path in files:
        rel = path.relative_to(root).as_posix()
        data = path.read_bytes()
        if rel in HISTORY or b"\0" in data:
            continue
        for n, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
            bad += [f"{rel}:{n}: {m}" for m in _DOC_PATH.findall(line) if not (root / m).is_file()]
    return bad


# ---------------------------------------------------------------------------------------------- the repository
def _git_checkout() -> bool:
    return shutil.which("git") is not None and (ROOT / ".git").exists()


needs_git = pytest.mark.skipif(not _git_checkout(), reason="needs git and a git checkout to list the tracked files")


@needs_git
def test_the_tracked_files_never_use_the_banned_word():
    hits = banned_word_hits(ROOT, tracked_files(ROOT), ALLOWED)
    assert hits == [], f"{len(hits)} lines use the word:\n" + "\n".join(hits)


@needs_git
def test_every_docs_page_the_code_and_configs_name_exists():
    files = [p for p in tracked_files(ROOT) if p.name != Path(__file__).name]  # this file plants missing ones
    assert missing_doc_pages(ROOT, files) == []


def test_the_readme_is_sized_for_reading_and_starts_with_the_two_commands():
    assert readme_problems(ROOT / "README.md") == []


def test_every_relative_link_and_image_in_the_docs_resolves():
    assert broken_links(ROOT, markdown_files(ROOT)) == []


# ---------------------------------------------------------------------------------------------- each check can fail
@needs_git
def test_the_word_check_finds_a_planted_word_and_honours_the_allow_list(tmp_path):
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    (tmp_path / "notes.md").write_text(f"A clean line.\nThe second {_WORD.upper()}S of training.\n")
    (tmp_path / "tool.py").write_text(f"ray_{_WORD}_dir = 1\nobsession = 'not the word'\n")
    (tmp_path / "picture.png").write_bytes(b"\x89PNG\0" + _WORD.encode())
    (tmp_path / "untracked.md").write_text(_WORD)
    subprocess.run(["git", "add", "notes.md", "tool.py", "picture.png"], cwd=tmp_path, check=True)
    files = tracked_files(tmp_path)
    hits = banned_word_hits(tmp_path, files, {})
    assert [h.split(": ", 1)[0] for h in hits] == ["notes.md:2", "tool.py:1"]
    allowed = {"tool.py": {f"ray_{_WORD}_dir = 1"}}
    assert [h.split(": ", 1)[0] for h in banned_word_hits(tmp_path, files, allowed)] == ["notes.md:2"]


def test_the_readme_check_refuses_a_long_readme_and_changed_commands(tmp_path):
    good = (ROOT / "README.md").read_text()
    readme = tmp_path / "README.md"
    readme.write_text(good + "more\n" * 300)
    assert any("lines" in p for p in readme_problems(readme))
    readme.write_text(good.replace(INSTALL_COMMANDS[1], "pip install -e . && python -m pytest"))
    assert any("install section" in p for p in readme_problems(readme))
    readme.write_text(good.replace("## Install", "## Setting up", 1))
    assert any("first section" in p for p in readme_problems(readme))


def test_the_link_check_finds_a_missing_file_and_a_path_outside(tmp_path):
    (tmp_path / "docs" / "how-to").mkdir(parents=True)
    (tmp_path / "docs" / "knot.png").write_bytes(b"png")
    (tmp_path / "README.md").write_text(
        "![knot](docs/knot.png) [guide](docs/how-to/gone.md#step) [thesis](../shared/seed/thesis.txt)\n"
        "[web](https://example.org) [here](#install) `[code](not/a/link.md)`\n"
        "```\n[fenced](not/a/link.md)\n```\n"
    )
    (tmp_path / "docs" / "how-to" / "page.md").write_text("![up](../knot.png) ![missing](../nope.png)\n")
    bad = broken_links(tmp_path, markdown_files(tmp_path))
    assert bad == [
        "README.md: docs/how-to/gone.md#step",
        "README.md: ../shared/seed/thesis.txt (outside the repository)",
        "docs/how-to/page.md: ../nope.png",
    ]


@needs_git
def test_the_page_check_finds_a_page_that_moved(tmp_path):
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    (tmp_path / "docs" / "how-to").mkdir(parents=True)
    (tmp_path / "docs" / "how-to" / "rerun.md").write_text("# Rerun\n")
    (tmp_path / "tool.py").write_text(
        '"""See ``docs/how-to/rerun.md`` and ``docs/rerun.md``."""\nOUT = "docs/knot.png"\n'
    )
    (tmp_path / "CHANGELOG.md").write_text("- docs/training.md became a tutorial\n")
    subprocess.run(["git", "add", "."], cwd=tmp_path, check=True)
    assert missing_doc_pages(tmp_path, tracked_files(tmp_path)) == [
        "tool.py:1: docs/rerun.md",
        "tool.py:2: docs/knot.png",
    ]
