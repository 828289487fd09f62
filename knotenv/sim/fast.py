"""Numpy helpers for the per-step hot path, each bit-identical to the call it replaces.

``np.clip`` goes through a Python wrapper that costs about 1.5 µs per call on a 12-vector, more than the
clipping; the env clips four times per step (issue #12's env overhead budget at fast fidelity).
"""

from __future__ import annotations

import numpy as np


def clip(x, lo, hi) -> np.ndarray:
    """``np.clip(x, lo, hi)`` for ``lo <= hi`` (NaN stays NaN), as two ufunc calls: 0.6 µs instead of 1.8 µs."""
    return np.minimum(np.maximum(x, lo), hi)
