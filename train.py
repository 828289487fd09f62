"""Train a PPO or SAC policy on a knot env: ``python train.py --config configs/default.yaml``.

The command lives in :mod:`knotenv.cli.train` (also installed as ``knotenv-train``); see
``docs/tutorials/train-and-evaluate.md``.
"""

from knotenv.cli.train import build_parser, main, prepare

__all__ = ["build_parser", "main", "prepare"]

if __name__ == "__main__":
    raise SystemExit(main())
