"""The evaluation harness on a pool of Ray actors (``python -m knotenv.cli.evaluate ... --ray``).

Each actor builds the same envs and policies as the serial harness once and keeps them between
episodes; the driver hands out ``(policy, episode)`` pairs one at a time to whichever actor is free.
Episode ``i`` runs :func:`knotenv.eval.episode.run_episode` with seed ``seed + i`` exactly as in the serial
harness, so the per-episode records are the serial ones (only ``wall_time`` differs) and they are
returned in episode order whatever order they finished in.

A worker that dies (its process killed, its node lost) makes the driver start a replacement actor and
put the episode back at the head of the queue; the next free worker runs it from its reset. An episode
is stored only from a call that returned, so none is lost or counted twice. An exception *raised* by
an episode (a bug, a broken env) is not retried: it propagates as it would serially.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from knotenv.distributed import check_address, check_fits, cluster_cpus, connect
from knotenv.eval.episode import make_env, run_episode
from knotenv.eval.executors import Executor, register_executor
from knotenv.eval.stats import summarize

MAX_ATTEMPTS = 3  # tries per episode before the run gives up (a worker that always dies on it)
SIDECARS = ("vecnormalize.pkl", "policy_meta.json")


def pack_policy(spec: str) -> dict[str, bytes] | None:
    """A ``.zip`` spec and the sidecar files next to it, as bytes, so a node without the file can load it."""
    if not spec.endswith(".zip"):
        return None
    p = Path(spec)
    files = {p.name: p.read_bytes()}
    for name in SIDECARS:
        for cand in (p.with_name(f"{p.stem}_{name}"), p.with_name(name)):
            if cand.is_file():
                files[cand.name] = cand.read_bytes()
    return files


class EpisodeWorker:
    """One env and one loaded policy per spec, kept for the actor's life (the Ray actor class body)."""

    def __init__(self, env_id, randomize, fidelity, config, specs, packs, seed):
        from knotenv.policies.loading import load_policy

        # only a shipped model needs a folder; ``cleanup`` removes it (a killed actor never runs finalizers)
        self._tmp = tempfile.TemporaryDirectory(prefix="knotenv-policies-") if any(packs) else None
        self.envs, self.pols = [], []
        for k, (spec, pack) in enumerate(zip(specs, packs, strict=True)):
            env = make_env(env_id, randomize, fidelity, config)
            path = spec
            if pack is not None:  # write the shipped zip + sidecars into a private folder on this node
                folder = Path(self._tmp.name) / str(k)
                folder.mkdir()
                for name, data in pack.items():
                    (folder / name).write_bytes(data)
                path = str(folder / Path(spec).name)
            pol = load_policy(path, env, seed)
            pol.name = spec
            self.envs.append(env)
            self.pols.append(pol)

    def ready(self) -> int:
        self._cpu0 = time.process_time()
        return os.getpid()

    def cleanup(self) -> None:
        """Remove the folder of shipped models (called by the driver before it kills the actor)."""
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def cpu_s(self) -> float:
        """CPU seconds this worker spent since it was ready (episodes and Ray calls; for benchmarks)."""
        return time.process_time() - self._cpu0

    def run(self, k: int, seed: int, die_at_step: int | None = None) -> dict:
        """Episode with seed ``seed`` for policy ``k``; ``die_at_step`` (tests only) kills this process mid-episode."""
        hooks = [] if die_at_step is None else [_DieAt(die_at_step)]
        return run_episode(self.envs[k], self.pols[k], seed, hooks=hooks).record()


class _DieAt:
    """Test hook: the worker process exits at env step ``n`` (a worker dying mid-episode)."""

    def __init__(self, n: int):
        self.n, self.steps = n, 0

    def on_step(self, env, obs, action, reward, info, policy):
        self.steps += 1
        if self.steps >= self.n:
            os._exit(1)


def _actor_cls(ray):
    # one CPU per actor: the env is single-threaded; no Ray-side restarts, the driver replaces dead workers
    return ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(EpisodeWorker)


class _Pool:
    def __init__(self, ray, args: tuple, n: int):
        self.ray, self.args, self.cls = ray, args, _actor_cls(ray)
        actors = [self.cls.remote(*args) for _ in range(n)]
        self.pids = self._wait_ready(actors)
        self.idle = deque(actors)

    def _wait_ready(self, actors) -> list[int]:
        try:
            return self.ray.get([a.ready.remote() for a in actors])
        except self.ray.exceptions.RayActorError as e:
            raise RuntimeError(f"a Ray evaluation worker failed to start: {e}") from None

    def replace(self, dead) -> None:
        self.ray.kill(dead)  # make sure it is gone even if only unreachable
        fresh = self.cls.remote(*self.args)
        self.pids += self._wait_ready([fresh])
        self.idle.append(fresh)

    def close(self, actors) -> None:
        try:  # a dead actor cannot clean up; what it left is in the OS temp folder
            self.ray.get([a.cleanup.remote() for a in actors], timeout=30)
        except (self.ray.exceptions.RayError, TimeoutError):
            pass
        for a in actors:
            self.ray.kill(a)


def run_policies(
    specs: list[str],
    env_id: str,
    episodes: int,
    seed: int,
    randomize: int,
    fidelity: str,
    config,
    *,
    address: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    max_attempts: int = MAX_ATTEMPTS,
    on_dispatch: Callable | None = None,
    die_at: dict | None = None,
) -> tuple[dict[str, dict], dict]:
    """Every policy's figures (as the serial harness's ``_run_policy``) and a run summary (the ``ray`` executor).

    Hooks for tests: ``on_dispatch(actor, spec, episode, attempt)`` after each hand-out (e.g. to
    ``ray.kill`` the actor); ``die_at={(spec, episode): step}`` makes that episode's *first* attempt kill
    its worker process at that step.
    """
    from tqdm.auto import tqdm

    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ValueError(f"workers={workers!r} is not allowed; give an integer >= 1")
    ray = connect(address)
    n_work = min(workers or cluster_cpus(), len(specs) * episodes)
    check_fits(n_work, f"workers={n_work}")
    packs = [pack_policy(s) for s in specs]
    t0 = time.perf_counter()
    pool = _Pool(ray, (env_id, randomize, fidelity, config, list(specs), packs, seed), n_work)
    startup_s = time.perf_counter() - t0
    queue = deque((k, i) for k in range(len(specs)) for i in range(episodes))
    attempts: dict[tuple[int, int], int] = {}
    records: dict[tuple[int, int], dict] = {}
    inflight: dict = {}
    retried = 0
    bar = tqdm(total=len(queue), desc=f"ray x{n_work}", unit="ep", disable=not progress, leave=False)
    try:
        while queue or inflight:
            while pool.idle and queue:
                actor = pool.idle.popleft()
                k, i = queue.popleft()
                attempts[k, i] = attempts.get((k, i), 0) + 1
                die = (die_at or {}).get((specs[k], i)) if attempts[k, i] == 1 else None
                inflight[actor.run.remote(k, seed + i, die)] = (actor, k, i)
                if on_dispatch is not None:
                    on_dispatch(actor, specs[k], i, attempts[k, i])
            (ref,), _ = ray.wait(list(inflight), num_returns=1)
            actor, k, i = inflight.pop(ref)
            try:
                rec = ray.get(ref)
            except ray.exceptions.RayTaskError as e:  # the episode itself raised: same as serially
                raise e.as_instanceof_cause() from None
            except ray.exceptions.RayActorError as e:
                if attempts[k, i] >= max_attempts:
                    raise RuntimeError(
                        f"policy {specs[k]!r} episode {i} (seed {seed + i}): its worker died {attempts[k, i]} times"
                    ) from e
                retried += 1
                queue.appendleft((k, i))
                pool.replace(actor)
                bar.set_postfix(retried=retried)
                continue
            if (k, i) in records:  # cannot happen: a pair is only re-queued after its call failed
                raise RuntimeError(f"episode {i} of {specs[k]!r} returned twice")
            records[k, i] = rec
            pool.idle.append(actor)
            bar.update(1)
        worker_cpu_s = sum(ray.get([a.cpu_s.remote() for a in pool.idle]))
    finally:
        bar.close()
        pool.close(list(pool.idle) + [a for a, _, _ in inflight.values()])
    results = {}
    for k, s in enumerate(specs):
        recs = [records[k, i] for i in range(episodes)]
        figures = summarize(recs)
        figures["per_episode"] = recs
        results[s] = figures
    info = {
        "workers": n_work,
        "retried_episodes": retried,
        "worker_pids": pool.pids,
        "startup_s": startup_s,
        "worker_cpu_s": worker_cpu_s,  # of the workers alive at the end, since each was ready
    }
    return results, info


EXECUTOR = register_executor(Executor("ray", check_address, run_policies))

__all__ = ["EXECUTOR", "EpisodeWorker", "pack_policy", "run_policies"]
