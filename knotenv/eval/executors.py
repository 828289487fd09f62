"""Where the harness plays its episodes when not in this process, picked by name.

The harness (:func:`knotenv.eval.harness.evaluate`) runs episodes here by default. An executor is a
name, a ``check(address)`` that refuses a bad address before any env is built, and a ``run(specs, env_id,
episodes, seed, randomize, fidelity, config, *, address, workers, progress) -> (figures, info)`` that gives
every policy's figures exactly as the serial harness does. ``ray`` (:mod:`knotenv.distributed.ray_eval`)
is one; it lives in a higher layer, so the harness never imports it: the executor registers itself with
:func:`register_executor` when its module is imported, and :func:`get_executor` imports a name it has not
seen from the ``knotenv.executors`` entry-point group (``pyproject.toml``), the way Python finds plugins.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points

GROUP = "knotenv.executors"


@dataclass(frozen=True)
class Executor:
    """A way to play the harness's episodes elsewhere (see the module docstring for the two calls)."""

    name: str
    check: Callable[[str | None], None]
    run: Callable[..., tuple[dict[str, dict], dict]]


_REGISTRY: dict[str, Executor] = {}


def register_executor(executor: Executor) -> Executor:
    """Make ``executor`` available to the harness under ``executor.name`` (registering it again replaces it)."""
    _REGISTRY[executor.name] = executor
    return executor


def get_executor(name: str) -> Executor:
    """The executor called ``name``: registered in this process, else loaded from its entry point."""
    if name not in _REGISTRY:
        for ep in entry_points(group=GROUP, name=name):
            found = ep.load()  # importing the module registers it; the entry point's object is the executor
            _REGISTRY.setdefault(name, found)
    if name not in _REGISTRY:
        known = sorted({*_REGISTRY, *(ep.name for ep in entry_points(group=GROUP))})
        raise ValueError(
            f"no evaluation executor {name!r} (known: {known}); the executors are declared in pyproject.toml's "
            f"[project.entry-points.{GROUP!r}]: reinstall knotenv (pip install -e .) if one is missing"
        )
    return _REGISTRY[name]


__all__ = ["GROUP", "Executor", "get_executor", "register_executor"]
