"""Numpy helpers for the per-step hot path, each bit-identical to the call it replaces.

``np.clip`` and ``np.interp`` go through Python wrappers that cost about 1.5 µs per call, more than the work on
the env's short arrays; the env clips four times and interpolates a warp a dozen times per step, the scripted
policy as often (issue #12's env overhead budget at fast fidelity).
"""

from __future__ import annotations

import numpy as np

try:  # the compiled function np.interp calls for real data, after its Python-level checks
    from numpy._core.multiarray import interp as _compiled_interp
except ImportError:  # numpy < 2
    from numpy.core.multiarray import interp as _compiled_interp


def clip(x, lo, hi) -> np.ndarray:
    """``np.clip(x, lo, hi)`` for ``lo <= hi`` (NaN stays NaN), as two ufunc calls: 0.6 µs instead of 1.8 µs."""
    return np.minimum(np.maximum(x, lo), hi)


def interp(x, xp, fp) -> np.ndarray:
    """``np.interp(x, xp, fp)`` for real ``fp`` without its Python wrapper: the same compiled call, the same bits."""
    return _compiled_interp(x, xp, fp, None, None)
