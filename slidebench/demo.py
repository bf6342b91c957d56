"""Roll out the scripted oracle (and a uniform-random policy) on every target task; print returns.

`python -m slidebench.demo [--episodes N] [--seed S]` — the quick-start check that the task
families are installed, physically solvable, and that their oracle reference returns hold here.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slidebench.config import positive_int
from slidebench.envs.oracle import episode_return, oracle, uniform_policy
from slidebench.envs.registry import make_env
from slidebench.envs.spec import targets


def main(argv: list[str] | None = None) -> None:
    """Print each target's oracle and random-policy returns and the seconds they took."""
    parser = argparse.ArgumentParser(prog="python -m slidebench.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=positive_int, default=10,
                        help="episodes per target and policy (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="env and random-policy seed (default: 0)")
    args = parser.parse_args(argv)
    print(f"{'target':<11} {'oracle mean ± std':>20} {'random mean':>12} {'s':>6}")
    for name in targets():
        start = time.perf_counter()
        env = make_env(name, seed=args.seed)
        policy = oracle(env)
        spec = env.action_spec()
        ours = [episode_return(env, policy) for _ in range(args.episodes)]
        rand = [episode_return(env, uniform_policy(spec, np.random.default_rng(args.seed + i)))
                for i in range(args.episodes)]
        print(f"{name:<11} {np.mean(ours):>12.2f} ± {np.std(ours):<5.2f} {np.mean(rand):>12.2f} "
              f"{time.perf_counter() - start:>6.1f}")


if __name__ == "__main__":
    main()
