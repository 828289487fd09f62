"""Command-line tools: ``python -m knotenv.cli.<tool>`` or the ``knotenv-<tool>`` scripts."""
