"""CLI of the evaluation harness: ``python -m knotenv.cli.evaluate`` (the code is in :mod:`knotenv.eval.harness`)."""

from knotenv.eval.harness import main

if __name__ == "__main__":
    raise SystemExit(main())
