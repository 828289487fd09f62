"""Two quick probes behind the RL rows' design choices, each a function and a command.

* :func:`action_mode_probe`: how often an *untrained* PPO policy (SB3's initialisation, Gaussian noise) verifies a
  knot when started ``back`` steps before the end of a scripted demonstration, in absolute and in delta action
  mode. The reverse curriculum starts there, so the mode whose untrained policy succeeds near the end gives the
  curriculum its first successes.
* :func:`reward_mode_probe`: on the first ladder rungs, how much shaping reward (the ``progress`` term of
  ``dense``, the ``stage`` term of ``staged``) an untrained Gaussian policy collects from the standard reset: a
  reward mode that gives none leaves PPO from scratch without a learning signal.

``python -m knotenv.learning.probes action-mode --json out.json`` (or ``reward-mode``).
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

from knotenv.atomic import write_json_atomic

DELTA = {"action.mode": "delta", "task.learning_obs": True, "task.w_action": 0.001}
ABSOLUTE = {"action.mode": "absolute", "task.learning_obs": True}


def action_mode_probe(demos: int = 4, backs=(5, 20, 50, 100), repeats: int = 2, seed: int = 50_000, path="/tmp"):
    """Success of an untrained PPO policy from ``back`` steps before each demo's end, per action mode."""
    import torch
    from stable_baselines3 import PPO

    from knotenv.envs.actions import DeltaFromAbsolute
    from knotenv.envs.knot import knot_task
    from knotenv.learning.demo_bank import record_demo_bank
    from knotenv.policies.loading import scripted_policy

    torch.set_num_threads(1)
    out = {}
    for mode, cfg in (("absolute", ABSOLUTE), ("delta", DELTA)):
        pol = None
        if mode == "delta":

            def pol(e):
                return DeltaFromAbsolute(scripted_policy("symmetric", e), knot_task(e))

        bank = f"{path}/probe_bank_{mode}.npz"
        meta = record_demo_bank(bank, seeds=range(seed, seed + demos), config=cfg, policy=pol)
        env = gym.make("knotenv/SymmetricKnot-v0", randomize=1, fidelity="fast", config=cfg)
        env.unwrapped.set_demo_bank(bank)
        model = PPO("MlpPolicy", env, policy_kwargs={"log_std_init": -0.5, "net_arch": [256, 256]}, seed=0)
        res = {"demos": len(meta["seeds"]), "lengths": meta["lengths"]}
        for back in backs:
            wins = 0
            for d, n in enumerate(meta["lengths"]):
                for rep in range(repeats):
                    obs, _ = env.reset(seed=rep, options={"start": "demo", "demo": d, "step": n - 1 - back})
                    done = False
                    while not done:
                        a, _ = model.predict(obs, deterministic=False)
                        obs, _, term, trunc, info = env.step(a)
                        done = term or trunc
                    wins += bool(info["is_success"])
            res[f"back_{back}"] = {"successes": wins, "episodes": repeats * len(meta["lengths"])}
        out[mode] = res
        env.close()
    return out


def reward_mode_probe(stages=("wrap_first", "wrap_second"), episodes: int = 6, seed: int = 20_000):
    """Shaping reward an untrained Gaussian policy (std e^-0.5, delta actions) collects per reward mode."""
    from knotenv import ladder_env_id

    out = {}
    for stage in stages:
        env_id = ladder_env_id("symmetric", stage)
        for mode in ("dense", "staged"):
            env = gym.make(env_id, randomize=1, fidelity="fast", config={**DELTA, "task.reward_mode": mode})
            rng = np.random.default_rng(0)
            shaped, reached, wins = [], [], 0
            for ep in range(episodes):
                env.reset(seed=seed + ep)
                done, total, top = False, 0.0, 0
                while not done:
                    a = np.clip(rng.normal(0.0, np.exp(-0.5), env.action_space.shape), -1, 1).astype(np.float32)
                    _, _, term, trunc, info = env.step(a)
                    done = term or trunc
                    t = info["reward_terms"]
                    total += abs(t.get("progress", 0.0)) + abs(t.get("stage", 0.0))
                    top = max(top, info["stage"])
                shaped.append(total)
                reached.append(int(top))
                wins += bool(info["is_success"])
            out[f"{stage} {mode}"] = {
                "shaping_abs_sum_per_episode": float(np.mean(shaped)),
                "episodes_with_shaping": int(np.sum(np.array(shaped) > 1e-9)),
                "stage_reached": reached,
                "successes": wins,
                "episodes": episodes,
            }
            env.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m knotenv.learning.probes", description=__doc__.split("\n")[0])
    ap.add_argument("probe", choices=("action-mode", "reward-mode"))
    ap.add_argument("--json", help="write the result here (atomically)")
    a = ap.parse_args(argv)
    res = action_mode_probe() if a.probe == "action-mode" else reward_mode_probe()
    print(json.dumps(res, indent=1))
    if a.json:
        write_json_atomic(a.json, res)
    return 0


__all__ = ["action_mode_probe", "reward_mode_probe"]

if __name__ == "__main__":
    raise SystemExit(main())
