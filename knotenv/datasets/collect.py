"""Scripted knot demonstrations as a Minari dataset (HDF5), and back into demos for behaviour cloning.

:func:`collect_dataset` plays a catalogued knot's scripted plan for ``episodes`` seeded episodes through
``minari.DataCollector``. With ``sigma > 0`` the env executes the script's action plus Gaussian noise
(:class:`knotenv.learning.dart.ActionNoise`: the DART demos of the main job, failures kept, D4RL's "medium"
idea). Per step the dataset holds:

* ``observations``, ``rewards``, ``terminations``, ``truncations``;
* ``actions``: the script's clean action (the behaviour-cloning label); what the env ran is
  ``infos["executed_action"]`` (equal to it when ``sigma = 0``);
* ``infos`` (one row more than actions: the reset's first): ``state`` (the full MuJoCo state,
  ``mj_getState`` with ``mjSTATE_INTEGRATION``; the randomized model is rebuilt from the seed and level),
  ``seed``, ``stage`` (the highest ladder stage reached, :mod:`knotenv.knots.stages`), ``knot_class``
  (an index into :data:`KNOT_CLASSES`, which the dataset's description lists), ``is_success``.

Reference scores for ``minari.get_normalized_score``: ``ref_min_score`` is the mean return of the random
policy and ``ref_max_score`` that of the scripted knot, each over ``ref_episodes`` harness episodes at the
dataset's level and fidelity, on seeds disjoint from the demonstrations'.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from knotenv.eval.episode import run_episode
from knotenv.eval.harness import evaluate_policy
from knotenv.knots import catalog
from knotenv.learning.dart import ActionNoise, Demos, check_sigma
from knotenv.policies.loading import load_policy

REF_SEED = 900_000  # the reference scores' episodes (disjoint from demos and evaluations)


def knot_classes() -> tuple[str, ...]:
    """``infos["knot_class"]`` indexes this tuple: no knot, then every catalogued knot."""
    return (catalog.NONE, *(s.name for s in catalog.specs()))


KNOT_CLASSES = knot_classes()


def step_info(env, info: dict, executed) -> dict:
    """The fixed per-step info schema of the datasets (the same keys and shapes at every step)."""
    u = env.unwrapped
    return {
        "state": np.asarray(u.sim.get_state()["x"], dtype=np.float64),
        "seed": np.int64(getattr(u, "_dataset_seed", -1)),
        "stage": np.int64(info.get("stage", 0)),
        "knot_class": np.int64(KNOT_CLASSES.index(str(info.get("knot_class", catalog.NONE)))),
        "is_success": np.bool_(info.get("is_success", False)),
        "executed_action": np.asarray(executed, dtype=np.float32),
    }


class _EndFlags(gym.Wrapper):
    """Keeps the last step's ``terminated``/``truncated`` (the episode loop's hooks do not see them)."""

    last = (False, False)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.last = (bool(terminated), bool(truncated))
        return obs, reward, terminated, truncated, info


class EpisodeRecorder:
    """An episode-loop hook that builds one ``minari.EpisodeBuffer`` per episode.

    (Minari's ``DataCollector`` builds the same buffers through ``jax.tree_util``; the infos here are flat
    arrays, so they are stacked directly, without that dependency.)
    """

    def __init__(self):
        self.buffers: list = []
        self._seed = -1

    def begin(self, seed: int) -> None:
        self._seed = int(seed)

    def on_reset(self, env, obs, info, policy) -> None:
        env.unwrapped._dataset_seed = self._seed
        n_act = env.action_space.shape[0]
        self._obs, self._act, self._rew = [np.array(obs, dtype=np.float32)], [], []
        self._infos = [step_info(env, info, np.zeros(n_act, dtype=np.float32))]

    def on_step(self, env, obs, action, reward, info, policy) -> None:
        clean = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        self._obs.append(np.array(obs, dtype=np.float32))
        self._act.append(clean)
        self._rew.append(float(reward))
        self._infos.append(step_info(env, info, info.get("executed_action", clean)))

    def end(self, terminated: bool, truncated: bool) -> None:
        from minari.data_collector import EpisodeBuffer

        n = len(self._act)
        term, trunc = [False] * n, [False] * n
        if n:
            term[-1], trunc[-1] = terminated, truncated or not terminated  # a stopped episode counts as truncated
        self.buffers.append(
            EpisodeBuffer(
                id=len(self.buffers),
                seed=self._seed,
                observations=np.stack(self._obs),
                actions=np.stack(self._act),
                rewards=list(self._rew),
                terminations=term,
                truncations=trunc,
                infos={k: np.stack([i[k] for i in self._infos]) for k in self._infos[0]},
            )
        )


def dataset_id(knot: str, randomize: int, sigma: float) -> str:
    kind = "scripted" if sigma == 0 else f"noise{round(sigma * 1000):03d}"  # noise020: sigma 0.020
    return f"knotenv/{knot}/L{randomize}-{kind}-v0"


def collect_dataset(
    knot: str = "symmetric",
    episodes: int = 1000,
    randomize: int = 1,
    sigma: float = 0.0,
    *,
    seed: int = 50_000,
    fidelity: str = "fast",
    config: dict | None = None,
    ref_episodes: int = 10,
    dataset_id_: str | None = None,
    verbose: bool = True,
):
    """Play and store the demos; returns the ``MinariDataset`` (under ``MINARI_DATASETS_PATH``)."""
    import minari

    spec = catalog.get(knot)  # KeyError naming the knots
    sigma = check_sigma(sigma)
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be an integer >= 1")
    if not isinstance(ref_episodes, int) or ref_episodes < 1:
        raise ValueError(f"ref_episodes={ref_episodes!r} must be an integer >= 1")
    ds_id = dataset_id_ or dataset_id(knot, randomize, sigma)
    t0 = time.perf_counter()
    base = gym.make(spec.env_id, randomize=randomize, fidelity=fidelity, config=config)
    env = _EndFlags(ActionNoise(base, sigma))
    rec = EpisodeRecorder()
    try:
        script = load_policy(spec.policy_name, env)
        wins = 0
        for i in range(episodes):
            rec.begin(seed + i)
            ep = run_episode(env, script, seed + i, hooks=[rec])
            rec.end(*env.last)
            wins += ep.success
            if verbose and (i + 1) % max(episodes // 10, 1) == 0:
                print(f"{ds_id}: {i + 1}/{episodes} episodes, {wins} verified knots")
        ref = {}
        for name in ("random", spec.policy_name):
            fig = evaluate_policy(
                name, spec.env_id, ref_episodes, REF_SEED, randomize, fidelity, config=config, progress=False
            )
            ref[name] = fig["return_mean"]
        classes = ", ".join(f"{k}={c}" for k, c in enumerate(KNOT_CLASSES))
        dataset = minari.create_dataset_from_buffers(
            dataset_id=ds_id,
            buffer=rec.buffers,
            env=base,
            algorithm_name=f"{spec.policy_name}" + (f" with DART action noise sigma={sigma}" if sigma else ""),
            code_permalink="https://github.com/knotenv/knotenv/tree/main/knotenv/datasets",
            author="knotenv",
            ref_min_score=float(ref["random"]),
            ref_max_score=float(ref[spec.policy_name]),
            description=(
                f"{episodes} scripted {knot} knot episodes ({spec.env_id}, randomize={randomize}, fidelity={fidelity}, "
                f"seeds {seed}..{seed + episodes - 1}, action noise sigma={sigma}); {wins} verified knots. actions: "
                "the script's clean action; infos: executed_action, state (mj_getState, mjSTATE_INTEGRATION), seed, "
                f"stage, knot_class ({classes}), is_success. Reference scores: mean return of random and of "
                f"{spec.policy_name} over {ref_episodes} episodes (seeds {REF_SEED}+)."
            ),
        )
    finally:
        env.close()
    if verbose:
        print(f"{ds_id}: {episodes} episodes, {wins} verified knots, {time.perf_counter() - t0:.0f} s")
    return dataset


def demos_from_dataset(dataset) -> Demos:
    """The dataset's (observation, action) pairs as :class:`Demos` for :func:`knotenv.learning.bc.clone`."""
    obs, act, lengths, wins, seeds = [], [], [], [], []
    for ep in dataset.iterate_episodes():
        n = len(ep.actions)
        obs.append(np.asarray(ep.observations[:n], dtype=np.float32))  # the state each action was chosen in
        act.append(np.asarray(ep.actions, dtype=np.float32))
        lengths.append(n)
        wins.append(bool(np.asarray(ep.infos["is_success"])[-1]))
        seeds.append(int(np.asarray(ep.infos["seed"])[0]))
    return Demos(
        np.concatenate(obs),
        np.concatenate(act),
        np.array(lengths),
        np.array(wins, dtype=bool),
        np.array(seeds),
        {"dataset_id": dataset.spec.dataset_id},
    )


__all__ = ["KNOT_CLASSES", "collect_dataset", "dataset_id", "demos_from_dataset", "knot_classes"]
