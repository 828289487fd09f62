"""The final evaluation's baseline, played while the policy trains (``final_eval.baseline_during_training``).

The baseline's episodes do not depend on the trained policy, so they need not wait for it. The training
sub-envs leave part of the cores idle (an episode's last env step holds the whole pull test, and the other
sub-env waits for it in lockstep; docs/explanation/scaling.md), and a background process at the lowest CPU priority
(nice 19) plays the baseline's final-evaluation episodes in that idle time. The final evaluation then plays
only the trained policy and takes the baseline's figures from this job (``evaluate(precomputed=...)``):
the same episodes, seeds and figures as playing both at the end.

The job writes ``eval_baseline.json`` (the harness's report for the baseline alone) and
``eval_baseline.log`` (its console output) into the run folder. If it fails, the final evaluation plays
the baseline itself and says so.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import traceback
from pathlib import Path
from typing import Any

REPORT = "eval_baseline.json"
LOG = "eval_baseline.log"
# The report fields that must match the final evaluation's for its figures to stand in for playing it there.
SETTINGS = ("env", "randomize", "fidelity", "episodes", "seed", "config")


def _play(kwargs: dict, log_path: str) -> None:
    """Child process: lowest priority, the harness on the baseline alone, console output to the log."""
    os.nice(19)
    from knotenv.eval.harness import evaluate

    with open(log_path, "w") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        try:
            evaluate(progress=False, **kwargs)
        except BaseException:
            traceback.print_exc()
            raise SystemExit(1) from None


class BaselineJob:
    """One background harness run of ``spec``; ``figures()`` waits for it and returns that policy's figures."""

    def __init__(self, run: Path, spec: str, settings: dict[str, Any]):
        self.run, self.spec, self.settings = Path(run), spec, settings
        self.report_path = self.run / REPORT
        self.report_path.unlink(missing_ok=True)  # a resumed run's old report must not stand in for this one
        kwargs = {"specs": [spec], "json_out": str(self.report_path), **settings}
        ctx = multiprocessing.get_context("spawn")
        self.proc = ctx.Process(target=_play, args=(kwargs, str(self.run / LOG)), daemon=True, name="baseline-eval")
        self.proc.start()

    def figures(self) -> dict | None:
        """The baseline's figures once the job ends, or None (with the reason printed) if it failed."""
        self.proc.join()
        why = None
        if self.proc.exitcode != 0:
            why = f"exit code {self.proc.exitcode} (see {self.run / LOG})"
        elif not self.report_path.is_file():
            why = f"no {REPORT} written"
        if why is None:
            report = json.loads(self.report_path.read_text())
            diff = [k for k in SETTINGS if report.get(k) != _expected(self.settings).get(k)]
            if diff:
                why = f"its report differs from the final evaluation's settings in {diff}"
            else:
                return report["policies"][self.spec]
        print(f"the baseline's background evaluation failed: {why}; playing it in the final evaluation")
        return None

    def stop(self) -> None:
        """End the job if it still runs (training interrupted or failed)."""
        if self.proc.is_alive():
            self.proc.terminate()
        self.proc.join()


def _expected(settings: dict) -> dict:
    """The report fields the harness writes for these evaluate() keyword arguments."""
    from knotenv.eval.harness import DEFAULT_ENV

    cfg = settings.get("config")
    return json.loads(
        json.dumps(
            {
                "env": settings.get("env_id", DEFAULT_ENV),
                "randomize": settings["randomize"],
                "fidelity": settings["fidelity"],
                "episodes": settings["episodes"],
                "seed": settings["seed"],
                "config": str(cfg) if isinstance(cfg, Path) else cfg,
            }
        )
    )  # as the report's JSON holds them (tuples become lists)


__all__ = ["LOG", "REPORT", "BaselineJob"]
