"""Write scripted knot demonstrations as a Minari dataset, or clone a policy from one.

    python -m knotenv.datasets collect --knot symmetric --episodes 1000 --randomize 1
    python -m knotenv.datasets collect --knot symmetric --episodes 100 --randomize 1 --noise 0.02
    python -m knotenv.datasets clone --dataset knotenv/symmetric/L1-noise020-v0 --out runs/bc-from-dataset

Datasets go under ``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``); read one back with
``minari.load_dataset(ID)``. ``clone`` fits a behaviour-cloning policy (knotenv/learning/bc.py) to a dataset's
(observation, action) pairs and writes ``model.zip`` with its statistics, ready for
``python -m knotenv.cli.evaluate --policy OUT/model.zip``.
"""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m knotenv.datasets", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("collect", help="play the scripted knot and store its episodes as a Minari dataset")
    c.add_argument("--knot", default="symmetric", help="a catalogued knot (default symmetric)")
    c.add_argument("--episodes", type=int, default=1000, help="episodes (default 1000)")
    c.add_argument("--randomize", type=int, default=1, help="randomization level (default 1)")
    c.add_argument("--noise", type=float, default=0.0, metavar="SIGMA", help="DART action noise std (default 0)")
    c.add_argument("--seed", type=int, default=50_000, help="episode i uses seed SEED+i (default 50000)")
    c.add_argument("--fidelity", default="fast", help="standard | fast (default fast)")
    c.add_argument("--ref-episodes", type=int, default=10, help="episodes per reference score (default 10)")
    c.add_argument("--dataset-id", help="default knotenv/<knot>/L<level>-<scripted|noiseNNN>-v0")
    k = sub.add_parser("clone", help="behaviour cloning from a dataset into an SB3 model")
    k.add_argument("--dataset", required=True, help="a Minari dataset id")
    k.add_argument("--out", required=True, help="output folder (model.zip, vecnormalize.pkl, policy_meta.json)")
    k.add_argument("--epochs", type=int, default=200)
    k.add_argument("--episodes", type=int, help="clone from the first N episodes only")
    return p


def _clone(args) -> None:
    import gymnasium as gym
    import minari
    import torch

    from knotenv.datasets.collect import demos_from_dataset
    from knotenv.learning import bc

    torch.set_num_threads(1)
    ds = minari.load_dataset(args.dataset)
    demos = demos_from_dataset(ds)
    if args.episodes:
        demos = demos.first(args.episodes)
    env = ds.recover_environment()
    if not isinstance(env.observation_space, gym.spaces.Box):
        raise ValueError("clone needs a flat state observation")
    model, vn, info = bc.clone(demos, env.observation_space, env.action_space, bc.BCConfig(epochs=args.epochs))
    path = bc.save(model, vn, args.out, {"dataset": args.dataset, "episodes": demos.episodes})
    print(f"cloned {demos.episodes} episodes ({info['samples']} steps, mse {info['final_mse']:.5f}) -> {path}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.command == "collect":
            from knotenv.datasets.collect import collect_dataset

            collect_dataset(
                args.knot,
                args.episodes,
                args.randomize,
                args.noise,
                seed=args.seed,
                fidelity=args.fidelity,
                ref_episodes=args.ref_episodes,
                dataset_id_=args.dataset_id,
            )
        else:
            _clone(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
