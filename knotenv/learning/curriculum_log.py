"""The reverse curriculum's learning curve: how far back the starts are and the success rate from them, logged
during training into ``curriculum.json`` (with the schedule, so a resumed run continues it) and ``curriculum.png``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from knotenv.atomic import atomic_write, write_json_atomic
from knotenv.envs.curriculum import ReverseCurriculum

ROLLING_EPISODES = 50  # training episodes the plotted success rate is taken over


def schedule_state(w: ReverseCurriculum) -> dict:
    """The shared schedule as JSON (for a resume): each demo's start, episodes and recent results."""
    return {"start": list(w.start), "episodes": list(w.episodes), "results": [list(map(bool, r)) for r in w.results]}


def restore_schedule(w: ReverseCurriculum, state: dict) -> None:
    if len(state["start"]) != len(w.start):
        raise ValueError("the saved curriculum has another number of demonstrations than the bank")
    w.start[:] = state["start"]
    w.episodes[:] = state["episodes"]
    for r, saved in zip(w.results, state["results"], strict=True):
        r.clear()
        r.extend(saved)


def curriculum_row(w: ReverseCurriculum, timesteps: int, recent: list[bool]) -> dict:
    """One learning-curve row: how far back the starts are and the success rate from them."""
    lengths = np.array(w.lengths, dtype=float)
    start = np.array(w.start, dtype=float)
    window = [x for r in w.results for x in r]
    return {
        "timesteps": int(timesteps),
        "progress": float(w.progress),
        "mean_steps_from_end": float(np.mean(lengths - 1 - start)),
        "mean_start_fraction": float(np.mean(start / np.maximum(lengths - 1, 1))),  # 1 = at the end, 0 = reset
        "demos_at_reset": int(np.sum(start == 0)),
        "success_rate_current_starts": float(np.mean(window)) if window else None,
        "success_rate_recent_episodes": float(np.mean(recent)) if recent else None,
        "recent_episodes": len(recent),
        "episodes": int(sum(w.episodes)),
    }


def rolling_success(rows: list[dict], episodes: int = ROLLING_EPISODES) -> list[float | None]:
    """Per row, the success rate of the training episodes over the last rows that hold ``episodes`` of them."""
    out = []
    for i in range(len(rows)):
        wins = n = 0.0
        for r in rows[i::-1]:
            k = r["recent_episodes"]
            if k:
                wins, n = wins + r["success_rate_recent_episodes"] * k, n + k
            if n >= episodes:
                break
        out.append(wins / n if n else None)
    return out


def plot_curriculum(rows: list[dict], png: Path, title: str) -> Path | None:
    """Progress, mean start and the rolling success rate from the current starts against env steps."""
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [r["timesteps"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    ax.plot(t, [100 * r["progress"] for r in rows], "-", color="C0", label="curriculum progress (% of the way back)")
    sr = [np.nan if x is None else 100 * x for x in rolling_success(rows)]
    label = f"success from the current starts (%, last {ROLLING_EPISODES} episodes)"
    ax.plot(t, sr, ".-", color="C1", alpha=0.7, label=label)
    ax.set_xlabel("env steps")
    ax.set_ylabel("%")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(t, [r["mean_steps_from_end"] for r in rows], "--", color="C2", label="mean start, steps before the end")
    ax2.set_ylabel("steps before the demo's end")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper left", fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    atomic_write(png, lambda tmp: fig.savefig(tmp, format="png"))
    plt.close(fig)
    return png


def log_callback(w: ReverseCurriculum, run: Path, log_freq: int, n_envs: int, rows: list[dict], title: str):
    from stable_baselines3.common.callbacks import BaseCallback

    class CurriculumLog(BaseCallback):
        """Every ``log_freq`` env steps: a curriculum row into ``curriculum.json`` (schedule included)."""

        def __init__(self):
            super().__init__()
            self.every = max(log_freq // n_envs, 1)
            self.recent: list[bool] = []

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    self.recent.append(bool(info.get("is_success", False)))
            if self.n_calls % self.every == 0:
                self.flush()
            return True

        def flush(self):
            rows.append(curriculum_row(w, self.num_timesteps, self.recent))
            self.recent = []
            write_curriculum(run, rows, w, title)

    return CurriculumLog()


def write_curriculum(run: Path, rows: list[dict], w: ReverseCurriculum, title: str) -> None:
    data = {"rows": rows, "schedule": schedule_state(w), "lengths": w.lengths}
    write_json_atomic(run / "curriculum.json", data)
    plot_curriculum(rows, run / "curriculum.png", title)


__all__ = [
    "curriculum_row",
    "log_callback",
    "plot_curriculum",
    "rolling_success",
    "restore_schedule",
    "schedule_state",
    "write_curriculum",
]
