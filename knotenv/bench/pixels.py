"""What pixel observations cost: env steps/s with state only, 1 × 84² and 2 × 84² cameras.

    MUJOCO_GL=egl python -m knotenv.bench.pixels [--fidelity fast] [--steps 300] [--runs 3] [--json OUT]

Also part of ``python -m knotenv.bench`` (block ``pixels``). Each run plays the
scripted symmetric knot for ``steps`` env steps in the three modes in lockstep
(one env per mode, the same actions, the modes' steps taken in turn so they
share the machine's load; the physics is identical, the pixel modes only add
rendering). Only ``env.step`` is timed; the policy is not. ``extra_step_time`` is
``step time(mode) / step time(state) - 1`` within one run (median over runs),
from wall time and from process CPU time; the CPU figure includes software
GL's worker threads, which the wall figure may hide on an idle second core.
``reset_s_randomize1``: mean reset wall time at randomize=1, where each reset
recompiles the model and a pixel env therefore also builds a new renderer.
Target (issue #16): 1 × 84² costs at most 30 % more than state at fast fidelity.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.bench.util import command_line, loadavg, summary, write_json_atomic
from knotenv.envs.headless_gl import PixelsUnavailableError
from knotenv.machine import machine_info
from knotenv.policies.scripted import SymmetricKnotPolicy

ENV_ID = "knotenv/SymmetricKnot-v0"
MODES = {  # name -> env kwargs
    "state": {},
    "1x84": {"obs_mode": "state+pixels", "pixels": {"cameras": ["closeup"]}},
    "2x84": {"obs_mode": "state+pixels", "pixels": {"cameras": ["closeup", "side"]}},
}
TARGET = 0.30


def _lockstep(envs: dict, seed: int, steps: int) -> dict:
    """``steps`` env steps of the scripted knot in every mode at once, step by step in turn.

    The scripted policy acts on the state env; every env gets the same action, so all
    follow the same trajectory (checked: the state parts stay bit-identical) and each
    step's timings in the different modes are taken a few milliseconds apart, under the
    same load. Returns env.step wall and process CPU seconds per mode.
    """
    t = {k: {"wall_s": 0.0, "cpu_s": 0.0, "steps": steps} for k in envs}
    obs = {k: e.reset(seed=seed)[0] for k, e in envs.items()}
    pol = SymmetricKnotPolicy(envs["state"])
    for _ in range(steps):
        a, _ = pol.predict(obs["state"])
        done = False
        for k, e in envs.items():
            c, w = time.process_time(), time.perf_counter()
            obs[k], _, term, trunc, _ = e.step(a)
            t[k]["wall_s"] += time.perf_counter() - w
            t[k]["cpu_s"] += time.process_time() - c
            done = term or trunc
        for k in envs:
            if k != "state" and not (obs[k]["state"] == obs["state"]).all():
                raise RuntimeError(f"mode {k} left the state trajectory: rendering changed the physics")
        if done:
            pol = SymmetricKnotPolicy(envs["state"])
            obs = {k: e.reset()[0] for k, e in envs.items()}
    return t


def _reset_s(fidelity: str, kw: dict, seed: int, resets: int = 5) -> float:
    """Mean ``reset`` wall time at randomize=1, where every reset recompiles the model (so a pixel env
    also builds a new renderer)."""
    env = gym.make(ENV_ID, fidelity=fidelity, randomize=1, **kw)
    try:
        env.reset(seed=seed)
        t = time.perf_counter()
        for i in range(resets):
            env.reset(seed=seed + 1 + i)
        return (time.perf_counter() - t) / resets
    finally:
        env.close()


def pixel_cost(fidelity: str = "fast", steps: int = 300, runs: int = 3, log=print) -> dict:
    per_run: list[dict] = []
    for r in range(runs):
        envs = {name: gym.make(ENV_ID, fidelity=fidelity, **kw) for name, kw in MODES.items()}
        try:
            row = _lockstep(envs, seed=r, steps=steps)
        finally:
            for e in envs.values():
                e.close()
        for name, kw in MODES.items():
            row[name]["reset_s"] = _reset_s(fidelity, kw, seed=100 + r)
        per_run.append(row)
        log(f"  run {r}: " + ", ".join(f"{k} {v['steps'] / v['wall_s']:.0f}/s" for k, v in row.items()))
    out: dict = {"fidelity": fidelity, "steps": steps, "runs": runs, "target_extra_1x84": TARGET, "modes": {}}
    for name in MODES:
        rr = [row[name] for row in per_run]
        fig = {
            "env_steps_per_s": summary([x["steps"] / x["wall_s"] for x in rr]),
            "env_steps_per_cpu_s": summary([x["steps"] / x["cpu_s"] for x in rr]),
            "reset_s_randomize1": summary([x["reset_s"] for x in rr]),
        }
        if name != "state":
            fig["extra_step_time"] = summary([row[name]["wall_s"] / row["state"]["wall_s"] - 1 for row in per_run])
            fig["extra_step_cpu"] = summary([row[name]["cpu_s"] / row["state"]["cpu_s"] - 1 for row in per_run])
        out["modes"][name] = fig
    extra = out["modes"]["1x84"]["extra_step_time"]["median"]
    out["extra_1x84"] = extra
    out["target_met"] = bool(extra <= TARGET)
    out["per_run"] = per_run
    return out


def safe_pixel_cost(*args, **kw) -> dict:
    """:func:`pixel_cost`, or ``{"skipped": why}`` where no headless GL is available."""
    try:
        return pixel_cost(*args, **kw)
    except PixelsUnavailableError as e:
        return {"skipped": str(e)}


def format_lines(res: dict) -> list[str]:
    if "skipped" in res:
        return [f"pixel observations: skipped ({res['skipped']})"]
    lines = [f"pixel observations ({res['fidelity']}, {res['runs']} run(s) x {res['steps']} steps): median (min-max)"]
    for name, f in res["modes"].items():
        s = f["env_steps_per_s"]
        line = f"  {name:6s} {s['median']:7.1f} env steps/s ({s['min']:.1f}-{s['max']:.1f})"
        if "extra_step_time" in f:
            e, c = f["extra_step_time"], f["extra_step_cpu"]
            line += f"   step time +{100 * e['median']:.1f} % wall, +{100 * c['median']:.1f} % CPU vs state"
        line += f"   reset (L1) {1e3 * f['reset_s_randomize1']['median']:.0f} ms"
        lines.append(line)
    verdict = "met" if res["target_met"] else "not met"
    lines.append(f"  target 1x84 <= +{100 * TARGET:.0f} % step time: {verdict} (+{100 * res['extra_1x84']:.1f} %)")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m knotenv.bench.pixels", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fidelity", default="fast", choices=("fast", "standard"))
    ap.add_argument("--steps", type=int, default=300, help="env steps per mode and run")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", type=Path, default=Path("runs/bench/bench_pixels.json"), metavar="OUT")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.runs < 1:
        ap.error("--steps and --runs must be >= 1")
    import torch

    torch.set_num_threads(1)
    load0 = loadavg()
    res = pixel_cost(args.fidelity, args.steps, args.runs)
    res.update(
        command=command_line(argv).replace("knotenv.bench", "knotenv.bench.pixels", 1),
        machine=machine_info(),
        load={"start": load0, "end": loadavg()},
    )
    print("\n".join(format_lines(res)))
    write_json_atomic(args.json, res)
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["MODES", "format_lines", "pixel_cost", "safe_pixel_cost"]
