"""What the command-line tools share: their parser, the ``--ray`` option and the one-line failure."""

from __future__ import annotations

import argparse
import sys


def make_parser(prog: str, doc: str | None, **kwargs) -> argparse.ArgumentParser:
    """An argument parser named ``prog`` whose description is the first paragraph of the tool's docstring."""
    return argparse.ArgumentParser(prog=prog, description=(doc or "").split("\n\n")[0], **kwargs)


def add_ray_argument(p: argparse.ArgumentParser, what: str) -> None:
    """``--ray [auto|ADDRESS]``: alone = this machine (or its running cluster), auto = the running cluster."""
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        metavar="auto|ADDRESS",
        help=f"{what}: alone = this machine (or its running cluster), auto = the running cluster, HOST:PORT = that "
        "head node (needs the [ray] extra; docs/how-to/ray.md)",
    )


def fail(prefix: str, error: object, code: int = 2) -> int:
    """Print ``prefix: error`` on one line of stderr and return the exit status ``code``."""
    print(f"{prefix}: {error}", file=sys.stderr)
    return code


def wrote(path: object) -> int:
    """Say where the tool's output went; the exit status 0."""
    print(f"wrote {path}")
    return 0


__all__ = ["add_ray_argument", "fail", "make_parser", "wrote"]
