"""An SB3 ``VecEnv`` whose sub-envs live in Ray actors (``train.py ... train.vec_env=ray``).

The ``n`` sub-envs are cut into contiguous groups; each group is a ``DummyVecEnv`` inside one Ray actor
(several envs per actor, one CPU each). SB3 learns on the driver and sees one vector of ``n`` envs:
``step`` sends each actor its slice of the actions and concatenates the answers in order; ``reset``
sends each actor its slice of the pending seeds and options. Because every group runs SB3's own
``DummyVecEnv`` (auto-reset, ``terminal_observation``, ``Monitor`` episode infos), the same seeds give
exactly the trajectories of one ``DummyVecEnv`` over the same ``n`` env factories.

Per step each actor receives its actions and returns observations, rewards, dones and infos; no
model weights move (docs/explanation/scaling.md has the byte counts). A dead actor is not replaced mid-rollout:
the run stops and ``train.py --resume`` continues it from its last checkpoint.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from knotenv.distributed import LOCAL, check_fits, cluster_cpus, connect


class EnvGroup:
    """A ``DummyVecEnv`` of some sub-envs (the Ray actor class body)."""

    def __init__(self, env_fns: list[Callable[[], gym.Env]]):
        from stable_baselines3.common.vec_env import DummyVecEnv

        import knotenv  # noqa: F401  (registers the env ids in the worker process)

        self.venv = DummyVecEnv(env_fns)

    def spaces(self):
        return self.venv.observation_space, self.venv.action_space

    def reset(self, seeds: list, options: list):
        self.venv._seeds, self.venv._options = list(seeds), list(options)  # what VecEnv.seed/set_options set
        obs = self.venv.reset()
        return obs, self.venv.reset_infos

    def step(self, actions: np.ndarray):
        self.venv.step_async(actions)
        return self.venv.step_wait()

    def get_attr(self, name: str, indices: list[int]):
        return self.venv.get_attr(name, indices)

    def has_attr(self, name: str) -> bool:
        return self.venv.has_attr(name)

    def set_attr(self, name: str, value: Any, indices: list[int]):
        self.venv.set_attr(name, value, indices)
        return []

    def env_method(self, name: str, args, kwargs, indices: list[int]):
        return self.venv.env_method(name, *args, indices=indices, **kwargs)

    def env_is_wrapped(self, wrapper_class, indices: list[int]):
        return self.venv.env_is_wrapped(wrapper_class, indices)

    def env_method_each(self, name: str, per_env_args: list[tuple], indices: list[int]):
        """Sub-env ``indices[k]`` calls ``name(*per_env_args[k])``, in turn (one actor's share of a parallel call)."""
        return [self.venv.env_method(name, *a, indices=[i])[0] for i, a in zip(indices, per_env_args, strict=True)]

    def close(self):
        self.venv.close()

    def cpu_s(self) -> float:
        """CPU seconds of this actor's process so far (for benchmarks)."""
        import time

        return time.process_time()


def _concat(parts: list, space: gym.Space):
    if isinstance(space, gym.spaces.Dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in space.spaces}
    return np.concatenate(parts)


def groups(n_envs: int, envs_per_actor: int) -> list[tuple[int, int]]:
    """Contiguous ``[lo, hi)`` slices of at most ``envs_per_actor`` envs each."""
    return [(lo, min(lo + envs_per_actor, n_envs)) for lo in range(0, n_envs, envs_per_actor)]


class RayVecEnv(VecEnv):
    """``env_fns`` split over Ray actors of ``envs_per_actor`` envs (default: spread over the cluster's CPUs)."""

    def __init__(
        self, env_fns: Sequence[Callable[[], gym.Env]], envs_per_actor: int | None = None, address: str | None = LOCAL
    ):
        n = len(env_fns)
        if n < 1:
            raise ValueError("RayVecEnv needs at least one env factory")
        if envs_per_actor is not None and (not isinstance(envs_per_actor, int) or envs_per_actor < 1):
            raise ValueError(f"envs_per_actor={envs_per_actor!r} is not allowed; give an integer >= 1")
        self._ray = ray = connect(address)
        per = envs_per_actor or math.ceil(n / cluster_cpus())
        self.slices = groups(n, per)
        check_fits(len(self.slices), f"{n} envs at {per} per actor (train.ray_envs_per_actor)")
        cls = ray.remote(num_cpus=1, max_restarts=0)(EnvGroup)
        self.actors = [cls.remote(list(env_fns[lo:hi])) for lo, hi in self.slices]
        obs_space, act_space = ray.get(self.actors[0].spaces.remote())
        self._refs: list | None = None
        self._closed = False
        super().__init__(n, obs_space, act_space)

    # ---------------------------------------------------------------- stepping
    def reset(self):
        refs = [
            a.reset.remote(self._seeds[lo:hi], self._options[lo:hi])
            for a, (lo, hi) in zip(self.actors, self.slices, strict=True)
        ]
        out = self._ray.get(refs)
        self.reset_infos = [info for _, infos in out for info in infos]
        self._reset_seeds()
        self._reset_options()
        return _concat([obs for obs, _ in out], self.observation_space)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        self._refs = [a.step.remote(actions[lo:hi]) for a, (lo, hi) in zip(self.actors, self.slices, strict=True)]

    def step_wait(self):
        out, self._refs = self._ray.get(self._refs), None
        obs = _concat([o for o, _, _, _ in out], self.observation_space)
        rews = np.concatenate([r for _, r, _, _ in out])
        dones = np.concatenate([d for _, _, d, _ in out])
        infos = [info for _, _, _, infos in out for info in infos]
        return obs, rews, dones, infos

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._ray.get([a.close.remote() for a in self.actors])
        finally:
            for a in self.actors:
                self._ray.kill(a)

    # ---------------------------------------------------------------- attributes, by global index
    def _by_actor(self, indices) -> list[tuple[int, list[int]]]:
        """``[(actor index, local indices)]`` for global ``indices``, in the order of the indices."""
        out: list[tuple[int, list[int]]] = []
        for i in self._get_indices(indices):
            g = next(k for k, (lo, hi) in enumerate(self.slices) if lo <= i < hi)
            if out and out[-1][0] == g:
                out[-1][1].append(i - self.slices[g][0])
            else:
                out.append((g, [i - self.slices[g][0]]))
        return out

    def _call(self, method: str, indices, *args) -> list:
        parts = self._by_actor(indices)
        refs = [getattr(self.actors[g], method).remote(*args, local) for g, local in parts]
        return [x for part in self._ray.get(refs) for x in part]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return self._call("get_attr", indices, attr_name)

    def has_attr(self, attr_name: str) -> bool:
        """Whether the sub-envs have ``attr_name``, asked where they live (a method does not pickle back)."""
        return all(self._ray.get([a.has_attr.remote(attr_name) for a in self.actors]))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        self._call("set_attr", indices, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return self._call("env_method", indices, method_name, method_args, method_kwargs)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return self._call("env_is_wrapped", indices, wrapper_class)

    def env_method_each(self, method_name: str, per_env_args: list[tuple]) -> list[Any]:
        """Sub-env ``i`` calls ``method_name(*per_env_args[i])``; the actors run their shares at the same time.

        What async rollouts need (:func:`knotenv.training.worker_rollout.call_each`): each sub-env plays its own
        rollout column in its actor, one call per rollout instead of one per step.
        """
        if len(per_env_args) != self.num_envs:
            raise ValueError(f"env_method_each needs {self.num_envs} argument tuples, got {len(per_env_args)}")
        refs = [
            a.env_method_each.remote(method_name, list(per_env_args[lo:hi]), list(range(hi - lo)))
            for a, (lo, hi) in zip(self.actors, self.slices, strict=True)
        ]
        return [x for part in self._ray.get(refs) for x in part]


__all__ = ["EnvGroup", "RayVecEnv", "groups"]
