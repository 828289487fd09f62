"""Evaluation harness: run policies for N seeded episodes and report comparable figures.

Function use::

    from knotenv.eval.harness import evaluate
    report = evaluate(["scripted-symmetric", "random"], "knotenv/SymmetricKnot-v0", episodes=20, seed=0,
                      randomize=0, fidelity="standard", json_out="eval.json")

CLI (see ``docs/how-to/evaluate.md``)::

    python -m knotenv.cli.evaluate --policy scripted-symmetric --policy random --episodes 20 --json eval.json

Episode ``i`` of every policy uses seed ``seed + i``, so policies are compared on
the same randomized scenes. All arguments are checked (and every policy loaded)
before the first episode runs.
"""

from __future__ import annotations

import json
import shlex
import types
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.atomic import write_json_atomic
from knotenv.config import FIDELITIES, flatten, make_config
from knotenv.envs.randomize import LEVELS
from knotenv.eval.episode import make_env, run_episode
from knotenv.eval.executors import get_executor
from knotenv.eval.stats import summarize
from knotenv.eval.table import print_table  # noqa: F401  (part of this module's API)
from knotenv.machine import machine_info
from knotenv.policies.loading import check_spec, load_policy

RERUN_LIVE = ("spawn", "serve")
RAY = "ray"  # the executor that ``ray=`` selects (registered by knotenv.distributed.ray_eval)
DEFAULT_ENV = "knotenv/SymmetricKnot-v0"


# ---------------------------------------------------------------------- checks
def _check_args(env_id: str, episodes: int, randomize: int, fidelity: str, config) -> None:
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} is not allowed; give an integer >= 1")
    if randomize not in LEVELS:
        raise ValueError(f"randomize={randomize!r} is not allowed; choose one of {sorted(LEVELS)}")
    if fidelity not in FIDELITIES:
        raise ValueError(f"fidelity={fidelity!r} is not allowed; choose one of {list(FIDELITIES)}")
    if env_id not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("knotenv/"))
        raise ValueError(f"env id {env_id!r} is not registered; choose one of {ours}")
    cfg = make_config(config, fidelity=fidelity)  # raises ConfigError naming the bad field
    if cfg.start.mode != "reset":  # evaluation always starts from the standard reset, never a demonstration state
        raise ValueError(f"start.mode={cfg.start.mode!r} is not allowed in an evaluation; it uses 'reset'")


def rerun_target(target: str, episode: int, n_recorded: int, policy_tag: str | None = None) -> str:
    """Where recording ``episode`` goes: ``spawn``/``serve`` unchanged; for ``X.rrd`` a file per episode.

    ``X.rrd`` itself when one episode is recorded, else ``X_ep{i}.rrd``; with several
    policies ``policy_tag`` is inserted too (``X_<tag>_ep{i}.rrd``) so no file is written twice.
    """
    if target in RERUN_LIVE:
        return target
    p = Path(target)
    parts = [p.stem] + ([policy_tag] if policy_tag else []) + ([f"ep{episode}"] if n_recorded > 1 else [])
    return str(p.with_name("_".join(parts) + p.suffix))


def _check_rerun(rerun: str | None, rerun_episodes: int | None) -> None:
    if rerun is not None and rerun not in RERUN_LIVE and not str(rerun).endswith(".rrd"):
        raise ValueError(f"rerun={rerun!r} is not allowed; give a path ending in .rrd, or one of {list(RERUN_LIVE)}")
    if rerun_episodes is not None and (not isinstance(rerun_episodes, int) or rerun_episodes < 1):
        raise ValueError(f"rerun_episodes={rerun_episodes!r} is not allowed; give an integer >= 1")


def _slug(spec: str) -> str:
    s = Path(spec).stem if spec.endswith(".zip") else spec
    return "".join(c if c.isalnum() or c in "-_" else "-" for c in s)


# ---------------------------------------------------------------------- one policy
def _resolve_policy(policy, env, seed: int):
    """A spec string, a policy object (has ``predict``) or a factory ``env -> policy``."""
    if isinstance(policy, str):
        return load_policy(policy, env, seed)
    if hasattr(policy, "predict"):
        return policy
    if callable(policy):
        return policy(env)
    raise ValueError(f"policy {policy!r} must be a spec string, an object with predict, or a factory env -> policy")


def _policy_name(policy) -> str:
    return getattr(policy, "name", None) or type(policy).__name__


def _run_policy(policy, env, episodes: int, seed: int, progress: bool, recorder_factory, record_episodes) -> dict:
    from tqdm.auto import tqdm

    name = _policy_name(policy)
    n_rec = episodes if record_episodes is None else min(record_episodes, episodes)
    records = []
    bar = tqdm(range(episodes), desc=name, unit="ep", disable=not progress, leave=False)
    for i in bar:
        rec = recorder_factory(i) if recorder_factory is not None and i < n_rec else None
        try:
            records.append(run_episode(env, policy, seed + i, hooks=[rec] if rec is not None else []).record())
        finally:
            if rec is not None:
                rec.close()
        bar.set_postfix(knots=sum(r["success"] for r in records))
    bar.close()
    figures = summarize(records)
    figures["per_episode"] = records
    return figures


def evaluate_policy(
    policy,
    env_id: str,
    episodes: int,
    seed: int,
    randomize: int = 0,
    fidelity: str = "standard",
    config=None,
    progress: bool = True,
    recorder_factory: Callable | None = None,
    record_episodes: int | None = None,
) -> dict:
    """Figures for one policy (see ``docs/reference/results-schema.md``).

    ``policy``: a spec (see :func:`policies.loading.load_policy`), a policy object, or a factory ``env -> policy``.
    ``recorder_factory(i)`` returns a recorder for episode ``i`` (``on_reset``, ``on_step``, ``close``); it is
    called for the first ``record_episodes`` episodes (all when ``None``).
    """
    _check_args(env_id, episodes, randomize, fidelity, config)
    if isinstance(policy, str):
        check_spec(policy)
    env = make_env(env_id, randomize, fidelity, config)
    try:
        pol = _resolve_policy(policy, env, seed)
        return _run_policy(pol, env, episodes, seed, progress, recorder_factory, record_episodes)
    finally:
        env.close()


# ---------------------------------------------------------------------- several policies
def equivalent_command(
    specs, env_id, episodes, seed, randomize, fidelity, config, json_out, rerun, rerun_episodes, ray=None, workers=None
) -> str:
    """The CLI line that reproduces a function call (config dicts become trailing ``key=value``)."""
    argv = [x for s in specs for x in ("--policy", s)]
    argv += [
        "--env",
        env_id,
        "--episodes",
        str(episodes),
        "--seed",
        str(seed),
        "--randomize",
        str(randomize),
        "--fidelity",
        fidelity,
    ]
    if json_out:
        argv += ["--json", str(json_out)]
    if rerun:
        argv += ["--rerun", rerun]
    if rerun_episodes:
        argv += ["--rerun-episodes", str(rerun_episodes)]
    if ray is not None:
        argv += ["--ray", ray] + (["--workers", str(workers)] if workers else [])
    if isinstance(config, (str, Path)):
        argv += ["--config", str(config)]
    elif isinstance(config, dict):
        argv += [f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in flatten(config).items()]
    return shlex.join(["python", "-m", "knotenv.cli.evaluate", *argv])


def _write_json_atomic(path: str | Path, data: dict) -> None:
    write_json_atomic(path, data, default=float)


def _default_recorder_cls():
    from knotenv.viz import EpisodeRecorder  # lazy: the harness works without the viz package

    return EpisodeRecorder


class _LiveRecorder:
    """One recorder for every recorded episode of a ``spawn``/``serve`` run (one viewer, one server).

    Each episode's ``on_reset`` starts the next episode inside the same recording; the per-episode
    ``close`` is a no-op and the real one happens once, after the report is written.
    """

    def __init__(self, recorder_cls, target: str, name: str):
        self.recorder_cls, self.target, self.name = recorder_cls, target, name
        self.rec = None

    def episode(self, i: int):
        if self.rec is None:
            self.rec = self.recorder_cls(self.target, self.name)
        return types.SimpleNamespace(on_reset=self.rec.on_reset, on_step=self.rec.on_step, close=lambda: None)

    def close(self):
        if self.rec is not None:
            self.rec.close()


def _policy_tags(specs: list[str]) -> list[str | None]:
    """File-name tags that tell policies' recordings apart (None when there is only one policy)."""
    if len(specs) == 1:
        return [None]
    slugs = [_slug(s) for s in specs]
    return [f"{sl}{k}" if slugs.count(sl) > 1 else sl for k, sl in enumerate(slugs)]


def _check_ray(ray: str | None, workers: int | None, rerun: str | None) -> None:
    if workers is not None and ray is None:
        raise ValueError("workers is only used with ray (--workers needs --ray)")
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ValueError(f"workers={workers!r} is not allowed; give an integer >= 1")
    if ray is not None:
        get_executor(RAY).check(ray)
        if rerun is not None:
            raise ValueError("rerun recording is not available with ray; record the episodes serially")


def _run_elsewhere(name, specs, env_id, episodes, seed, randomize, fidelity, config, address, workers, progress):
    """Every policy's figures from the executor ``name`` (see :mod:`knotenv.eval.executors`)."""
    results, info = get_executor(name).run(
        specs, env_id, episodes, seed, randomize, fidelity, config, address=address, workers=workers, progress=progress
    )
    print(f"{name}: {info['workers']} workers, {info['retried_episodes']} episodes retried on another worker")
    return results


def evaluate(
    specs: list[str],
    env_id: str = DEFAULT_ENV,
    episodes: int = 20,
    seed: int = 0,
    randomize: int = 0,
    fidelity: str = "standard",
    config=None,
    json_out=None,
    rerun: str | None = None,
    rerun_episodes: int | None = None,
    progress: bool = True,
    command: str | None = None,
    recorder_cls: Callable | None = None,
    console=None,
    ray: str | None = None,
    workers: int | None = None,
    precomputed: dict[str, dict] | None = None,
) -> dict:
    """Evaluate several policies side by side; print one table; optionally write the report as JSON.

    ``recorder_cls(target, name)`` builds a recorder (default ``knotenv.viz.EpisodeRecorder``, imported only
    when ``rerun`` is given). ``command`` is recorded verbatim (the CLI passes its argv); by default the
    equivalent CLI line is reconstructed. ``ray`` (``"local"``, ``"auto"`` or a cluster address) runs the
    episodes on ``workers`` Ray actors (default: one per cluster CPU) with the same per-episode results
    (see :mod:`knotenv.distributed.ray_eval`). ``precomputed`` maps some of ``specs`` to their figures from an
    earlier run of this harness with the same settings (e.g. a baseline evaluated while a policy trained,
    :mod:`knotenv.training.baseline_job`); those policies are not played again and keep their place in the report.
    """
    specs = list(specs)
    precomputed = dict(precomputed or {})
    stray = sorted(set(precomputed) - set(specs))
    if stray:
        raise ValueError(f"precomputed figures for policies that are not evaluated: {stray}")
    to_play = [s for s in specs if s not in precomputed]
    if not specs:
        raise ValueError("give at least one policy spec")
    dup = sorted({s for s in specs if specs.count(s) > 1})
    if dup:
        raise ValueError(f"policy specs must be distinct; repeated: {dup}")
    for s in specs:
        check_spec(s)
    _check_args(env_id, episodes, randomize, fidelity, config)
    _check_rerun(rerun, rerun_episodes)
    _check_ray(ray, workers, rerun)
    if rerun is not None and recorder_cls is None:
        recorder_cls = _default_recorder_cls()
    if command is None:
        command = equivalent_command(
            specs, env_id, episodes, seed, randomize, fidelity, config, json_out, rerun, rerun_episodes, ray, workers
        )
    # Build every env and load every policy first, so a broken checkpoint fails before any episode.
    envs, pols = [], []
    live = _LiveRecorder(recorder_cls, rerun, f"evaluate {env_id}") if rerun in RERUN_LIVE else None
    try:
        for s in to_play:
            envs.append(make_env(env_id, randomize, fidelity, config))
            pols.append(load_policy(s, envs[-1], seed))
        if ray is not None and to_play:
            args = (to_play, env_id, episodes, seed, randomize, fidelity, config, ray, workers, progress)
            results = _run_elsewhere(RAY, *args)
        else:
            results = {}
            n_rec = episodes if rerun_episodes is None else min(rerun_episodes, episodes)
            tags = dict(zip(specs, _policy_tags(specs), strict=True))
            for s, env, pol in zip(to_play, envs, pols, strict=True):
                tag = tags[s]
                factory = None
                if live is not None:
                    factory = live.episode
                elif rerun is not None:

                    def factory(i, s=s, tag=tag):
                        return recorder_cls(rerun_target(rerun, i, n_rec, tag), f"{s} ep{i} seed{seed + i}")

                results[s] = _run_policy(pol, env, episodes, seed, progress, factory, rerun_episodes)
        report = {
            "command": command,
            "env": env_id,
            "randomize": randomize,
            "fidelity": fidelity,
            "episodes": episodes,
            "seed": seed,
            "config": config if not isinstance(config, Path) else str(config),
            "machine": machine_info(),
            "policies": {s: precomputed[s] if s in precomputed else results[s] for s in specs},
        }
        print_table(report, console=console)
        if json_out:
            _write_json_atomic(json_out, report)
    finally:
        for env in envs:
            env.close()
        if live is not None:
            live.close()  # last: for "serve" this keeps serving until Ctrl-C
    return report
