"""The evaluation harness: one episode loop, statistics and tables (CLI: ``python -m knotenv.cli.evaluate``)."""
