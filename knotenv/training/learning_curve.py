"""The run folder's ``learning_curve.png``: the periodic evaluations' success rate and mean return."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from knotenv.training import run_dir as rd


def plot_learning_curve(npz_path: Path, png_path: Path, title: str) -> Path | None:
    """Success rate (and mean return) vs timesteps from the EvalCallback's ``evaluations.npz``."""
    if not npz_path.is_file():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with np.load(npz_path) as d:
        steps = d["timesteps"]
        ret = d["results"].mean(axis=1)
        succ = d["successes"].mean(axis=1) if "successes" in d else None
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    if succ is not None:
        ax.plot(steps, 100 * succ, "o-", color="C0", label="success rate")
    ax.set_xlabel("env steps")
    ax.set_ylabel("eval success rate (%)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(steps, ret, "s--", color="C1", alpha=0.6, label="mean return")
    ax2.set_ylabel("eval mean return")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    rd.atomic_write(png_path, lambda tmp: fig.savefig(tmp, format="png"))
    plt.close(fig)
    return png_path


__all__ = ["plot_learning_curve"]
