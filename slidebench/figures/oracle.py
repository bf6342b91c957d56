"""The scripted oracle's reference return per target, cached in results/oracle.csv.

`python -m slidebench.figures oracle [--results results/] [--episodes 50] [--seed 0]` rolls out
`slidebench.oracle(env)` (a scripted policy that reads the true task parameters: a rollout, not
training) and, for scale, a uniform-random policy, on `slidebench.make_env(target, seed=...)`,
then writes one row per target. Every figure reads that file thereafter, so figures read
results/ only. 50 episodes is the paper's evaluation size. Each row carries a fingerprint of the
env code and task specs it came from (envs.version.env_fingerprint); a figure warns when it no longer
matches, and `--if-stale` recomputes only then.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from slidebench.envs.version import env_fingerprint
from slidebench.figures import PROG
from slidebench.figures.data import ORACLE_FILE, TARGETS, oracle_is_stale

EPISODES = 50
ORACLE_COLUMNS = ("task", "episodes", "seed", "oracle_return", "oracle_std", "random_return", "random_std",
                  "fingerprint")


def rollout(tasks: Sequence[str] = TARGETS, episodes: int = EPISODES, seed: int = 0) -> pd.DataFrame:
    """Oracle and random-policy mean/std returns over `episodes` episodes per target."""
    # the envs (MuJoCo) only when this command runs
    from slidebench.envs.oracle import episode_return, oracle, uniform_policy
    from slidebench.envs.registry import make_env

    rows = []
    fingerprint = env_fingerprint()
    for task in tasks:
        env = make_env(task, seed=seed)
        policy = oracle(env)
        ours = [episode_return(env, policy) for _ in range(episodes)]
        rand_env = make_env(task, seed=seed)
        uniform = uniform_policy(rand_env.action_spec(), np.random.default_rng(seed))
        rand = [episode_return(rand_env, uniform) for _ in range(episodes)]
        rows.append({"task": task, "episodes": episodes, "seed": seed,
                     "oracle_return": float(np.mean(ours)), "oracle_std": float(np.std(ours)),
                     "random_return": float(np.mean(rand)), "random_std": float(np.std(rand)),
                     "fingerprint": fingerprint})
    return pd.DataFrame(rows, columns=list(ORACLE_COLUMNS))


def write(table: pd.DataFrame, root: str | Path) -> Path:
    """results/oracle.csv, written whole (a temporary file renamed over it)."""
    path = Path(root) / ORACLE_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".csv.tmp")
    table.to_csv(tmp, index=False, float_format="%.6g")
    tmp.replace(path)
    return path


def main(argv: list[str] | None = None) -> int:
    """Compute (or refresh) results/oracle.csv."""
    import argparse

    p = argparse.ArgumentParser(prog=f"{PROG} oracle", description=__doc__.splitlines()[0])
    # results/, not the figures' results/mini: every scale's figures find it there (data.oracle_path)
    p.add_argument("--results", type=Path, default=Path("results"),
                   help="results root that gets oracle.csv (default: results/)")
    p.add_argument("--episodes", type=int, default=EPISODES,
                   help="episodes per target and policy (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="env and random-policy seed (default: 0)")
    p.add_argument("--tasks", nargs="*", default=list(TARGETS), help="targets (default: all six)")
    p.add_argument("--if-stale", action="store_true",
                   help="only when results/oracle.csv is missing, lacks a task, or was computed from "
                        "other env code or task specs")
    args = p.parse_args(argv)
    path = Path(args.results) / ORACLE_FILE
    if args.if_stale and path.is_file():
        current = pd.read_csv(path, dtype={"fingerprint": str}).set_index("task")
        if set(args.tasks) <= set(current.index) and not oracle_is_stale(current) \
                and "fingerprint" in current.columns:
            print(f"{path} is up to date")
            return 0
    start = time.perf_counter()
    table = rollout(args.tasks, args.episodes, args.seed)
    path = write(table, args.results)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print(f"wrote {path} ({time.perf_counter() - start:.0f} s)")
    return 0
