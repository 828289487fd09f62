"""The loom cycle's record of the patch: each knot's cell of the carpet grid, the summary (pattern fidelity,
throughput, time shares) and the failure counts (a mixin of :class:`knotenv.envs.loom_cycle.LoomCycleEnv`, which
owns the pattern, the mechanisms and the loom's clocks used here)."""

from __future__ import annotations

import dataclasses
from collections import Counter
from typing import Any

import numpy as np

from knotenv.config import KnotEnvConfig
from knotenv.configtree import overrides_from
from knotenv.loom.patterns import cell_ok
from knotenv.loom.yarn_colour import yarn_rgba

LOOM_MECHANISMS = ("heddle", "weft", "sley", "arm", "colour", "geneva", "knife", "cutter")


class LoomRecord:
    """The carpet grid's cells and the patch's summary."""

    def _record_knot(self, info_k: dict) -> dict:
        pull = float(info_k.get("pull_time") or 0.0)  # clearing the weaver, settling and both pulls
        if info_k.get("unstable"):  # MuJoCo may have reset the inner data: count the steps instead
            t_knot = self._knot_steps * self.knot_task.dt
        else:
            t_knot = float(info_k["sim_time"]) - pull
        self.times["knot"] += t_knot
        self.times["pull_test"] += pull
        color, target = int(self._yarn_color), int(self.pattern.grid[self.row, self.col])
        pal = self.pattern.palette
        self.busy["knot"] += t_knot
        self.busy["pull_test"] += pull
        cell = {
            "class": info_k.get("knot_class"),
            "color": color,
            "target_color": target,
            "rgb": pal[color] if 0 <= color < len(pal) else None,
            "target_rgb": pal[target],
            "holds": info_k.get("knot_holds"),
            "time": t_knot,
            "verified": bool(info_k.get("is_success", False)),
            "failure_reason": info_k.get("failure_reason"),
            "finished_at": self.loom_time,
            "warp_pitch": info_k.get("warp_pitch"),  # the loom's warps at this pair
            "warp_tension": info_k.get("warp_tension"),
            "fell_height": self.mech.fell_z,
            "pile": dict(self._pile),  # handlings, Geneva slips and knife retries of its preparation
        }
        self.carpet[self.row][self.col] = cell
        shape = info_k.get("knot_shape")
        keep = self.lc.sim.neighbour_knots and cell["verified"] and shape is not None
        self._neighbour = (np.asarray(shape), yarn_rgba(self.knot_task.sim.model)) if keep else None
        return cell

    def summary(self) -> dict[str, Any]:
        """Pattern fidelity, throughput, row time and time shares of the patch so far."""
        cells = [c for row in self.carpet for c in row]
        done = [c for c in cells if c is not None]
        ok = sum(cell_ok(c) for c in done)
        t = self.loom_time
        t_pull = self.times["pull_test"]
        t_all = t if self.lc.sim.count_pull_test else t + t_pull
        shares = {m: (self.times[m] / t if t > 0 else 0.0) for m in (*LOOM_MECHANISMS, "knot")}
        if self.lc.sim.count_pull_test:
            shares["pull_test"] = t_pull / t if t > 0 else 0.0
        return {
            "rows": self.pattern.rows,
            "knots": self.pattern.knots,
            "knots_total": len(cells),
            "knots_done": len(done),
            "knots_ok": int(ok),
            "pattern_fidelity": ok / len(cells),
            "loom_time": t,
            "pull_test_time": t_pull,
            "pull_test_counted": self.lc.sim.count_pull_test,
            "knots_per_minute": 60.0 * len(done) / t if t > 0 else 0.0,
            "knots_per_minute_with_pull_test": 60.0 * len(done) / t_all if t_all > 0 else 0.0,
            "seconds_per_knot": t / len(done) if done else None,
            "row_time_mean": float(np.mean(self.row_times)) if self.row_times else None,
            "row_times": list(self.row_times),
            "times": dict(self.times),
            "time_shares": shares,
            "loads": dict(self.mech.loads),
            "busy_times": dict(self.busy),
            "pile_prep_hidden_time": self.hidden_time,
            "failures": self.failures(),
            "fault_events": dict(self.mech.fault_counts),
            "fault": self._fault,
            "fault_cause": self._fault_cause,
        }

    def failures(self) -> dict[str, int]:
        """Knots that do not count, per cause, plus knots never tied because the loom halted."""
        out: Counter = Counter()
        for row in self.carpet:
            for c in row:
                if c is None:
                    if self._fault:
                        out[f"not tied: loom halted ({self._fault_cause})"] += 1
                elif not cell_ok(c):
                    out[cell_failure(c)] += 1
        return dict(out)


def with_neighbour_knot(config: Any) -> Any:
    """The knot env config with ``fell.neighbour_knot`` on (for a dict, a YAML path, None or a KnotEnvConfig)."""
    if isinstance(config, KnotEnvConfig):
        return dataclasses.replace(config, fell=dataclasses.replace(config.fell, neighbour_knot=True))
    over = dict(overrides_from(config, "config"))
    if isinstance(over.get("env"), dict):
        over["env"] = {**over["env"], "fell.neighbour_knot": True}
    else:
        over["fell.neighbour_knot"] = True
    return over


def cell_failure(c: dict) -> str:
    """Why a knotted cell does not count: the knot env's failure, no pile presented, or the wrong colour."""
    if not c.get("verified"):
        return f"knot: {c.get('failure_reason') or 'not verified'}"
    if c.get("color", -1) < 0:
        return "no pile presented"
    if c.get("color") != c.get("target_color"):
        return "wrong colour"
    return "knot: did not hold"
