"""Reference trajectories: the refactor guard.

A short scripted episode per knot plus a random-action run, recorded as arrays, together with where they were
recorded (CPU, Python and library versions). ``tests/test_reference_trajectory.py`` replays them and compares
them to the stored file, so a change that alters the simulation fails until the file is regenerated on purpose:

    python -m tests.reference_trajectory      # rewrites tests/data/reference_trajectories.npz

Regenerate only for a change that is meant to alter the physics, and say so in the commit.

How they are compared (:func:`compare`): floating-point fields agree to a few float32 units in the last place,
never bit for bit, because no one promises bit-identical floating point across CPUs and library versions.
Integers, knot classes, termination flags and episode lengths must agree exactly. A case whose contacts make
it chaotic compares its floats only over the steps before that point (``float_steps``, measured with
``--sensitivity``) and its discrete outcome over the whole episode.
"""

from __future__ import annotations

import json
import platform
import sys
from dataclasses import dataclass
from datetime import date
from pathlib import Path

import gymnasium as gym
import numpy as np

import knotenv  # noqa: F401  (registers the env ids)
from knotenv.atomic import atomic_write
from knotenv.machine import cpu_model, git_state, versions

PATH = Path(__file__).parent / "data" / "reference_trajectories.npz"
META_KEY = "__meta__"
# float tolerance: 16 float32 ulps relative, and an absolute floor for values that cancel to about zero
RTOL = 16 * float(np.finfo(np.float32).eps)
ATOL = 1e-9


@dataclass(frozen=True)
class Case:
    env_id: str
    level: int
    seed: int
    policy: str  # "scripted" or "random"
    steps: int
    # steps whose floats are compared (None: all). A perturbation of 1e-15 of qpos in random_L2_seed5 stays
    # below 1e-16 for 26 steps and reaches 5 float32 ulps at step 28, where a contact event amplifies it
    # (a 1e-9 perturbation reaches 7.5 there): `python -m tests.reference_trajectory --sensitivity`
    float_steps: int | None = None


CASES = {
    "symmetric_L1_seed3": Case("knotenv/SymmetricKnot-v0", 1, 3, "scripted", 80),
    "asymmetric_L0_seed0": Case("knotenv/AsymmetricKnot-v0", 0, 0, "scripted", 50),
    "random_L2_seed5": Case("knotenv/SymmetricKnot-v0", 2, 5, "random", 30, float_steps=26),
}
FLOAT_FIELDS = ("obs", "reward")
EXACT_FIELDS = ("knot_class", "done")


def record(case: str, perturb: float = 0.0) -> dict[str, np.ndarray]:
    """One case's trajectory: observations, rewards, per-step knot class and the final (terminated, truncated).

    ``perturb`` scales the reset's joint positions by ``1 + perturb`` (the sensitivity measurement only).
    """
    from knotenv.policies.loading import load_policy

    c = CASES[case]
    env = gym.make(c.env_id, fidelity="fast", randomize=c.level)
    if c.policy == "scripted":
        policy = load_policy("scripted-" + c.env_id.split("/")[1].split("Knot")[0].lower(), env)
    else:
        policy = load_policy("random", env, seed=c.seed)
    obs, _ = env.reset(seed=c.seed)
    if perturb:
        env.unwrapped.sim.data.qpos[:] *= 1.0 + perturb
    if hasattr(policy, "reset"):
        policy.reset()
    out_obs, out_rew, classes, done = [obs], [], [], (False, False)
    for _ in range(c.steps):
        a, _ = policy.predict(obs, deterministic=True)
        obs, r, te, tr, info = env.step(a)
        out_obs.append(obs)
        out_rew.append(r)
        classes.append(info["knot_class"])
        done = (bool(te), bool(tr))
        if te or tr:
            break
    env.close()
    return {
        f"{case}/obs": np.array(out_obs),
        f"{case}/reward": np.array(out_rew),
        f"{case}/knot_class": np.array(classes, dtype="U16"),
        f"{case}/done": np.array(done),
    }


def compare(case: str, got: dict[str, np.ndarray], ref) -> None:
    """Raise AssertionError where ``got`` and the reference disagree beyond what any machine may differ by."""
    n = CASES[case].float_steps
    for field in EXACT_FIELDS:
        key = f"{case}/{field}"
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
    for field in FLOAT_FIELDS:
        key = f"{case}/{field}"
        assert got[key].shape == ref[key].shape, f"{key}: episode length changed"
        a, b = (got[key], ref[key]) if n is None else (got[key][:n], ref[key][:n])
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=ATOL, err_msg=key)


def provenance() -> dict:
    """Where the references were recorded: CPU, Python, platform, library versions, commit and date."""
    return {
        "cpu_model": cpu_model(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "versions": versions(("mujoco", "numpy", "gymnasium", "torch", "stable-baselines3")),
        "git": git_state(),
        "date": date.today().isoformat(),
    }


def record_all() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for case in CASES:
        out.update(record(case))
    out[META_KEY] = np.array(json.dumps(provenance()))
    return out


def sensitivity() -> None:
    """Print, per case and step, how far a tiny perturbation of the reset state moves the observation."""
    for case in CASES:
        base = record(case)[f"{case}/obs"]
        for eps in (1e-15, 1e-9):
            other = record(case, perturb=eps)[f"{case}/obs"]
            n = min(len(base), len(other))
            dev = np.abs(base[:n].astype(np.float64) - other[:n]).max(axis=1)
            print(f"{case} perturb {eps:g}: max |d obs| per step", " ".join(f"{d:.1e}" for d in dev))


if __name__ == "__main__":
    if "--sensitivity" in sys.argv:
        sensitivity()
    else:
        data = record_all()
        atomic_write(PATH, lambda tmp: np.savez_compressed(tmp, **data))
        print(f"wrote {PATH}")
