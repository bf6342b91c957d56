"""`python -m slidebench.figures skills RUN_DIR... [--target T] [--episodes N] [--seed S]
[--out DIR] [--if-stale]`: each pre-trained skill alone on a target task, without pi_h.

A target stage composes the skills pre-training left. When every skill alone leaves the target's
objects where they are, pi_h has nothing to compose and the skills must be learned again from the
target's reward, which is what HRL does from scratch: a skill method's target curve then says
little about its pre-training. So, per skill z of a pre-training run (its skills.pt), `--episodes`
greedy episodes of pi_l(a|s,z) on the target from the same initial states for every skill: the
mean return, the share of episodes that moved an object (`behaviour.MOVED`) and the fingertip's
lowest point. The rollout is cached beside the run's results as `skills-on-<target>.csv` (as the
oracle's in results/oracle.csv, with the env fingerprint), so the figure and REPORT.md read
results only; `--if-stale` reuses a cache made with the same episodes, seed and env code. Writes
skills-<target>.png/.pdf to OUT (default: the current folder).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from matplotlib.figure import Figure
from matplotlib.ticker import PercentFormatter

from slidebench.envs.version import env_fingerprint
from slidebench.figures import PROG
from slidebench.figures.behaviour import MOVED
from slidebench.figures.data import TARGETS, read_oracle
from slidebench.figures.plotting import ORACLE_STYLE, method_label, save

NAME = "skills"
EPISODES = 10
"""Greedy episodes per skill (our choice: 64 skills x 10 episodes is ~1 min of one core; a
skill that moves an object in 1 of 10 episodes shows up)."""
COLUMNS = ("skill", "mean_return", "std_return", "moved_share", "lowest_tip", "episodes", "seed",
           "target", "fingerprint")


class NotASkillRun(ValueError):
    """A run directory without pre-trained skills this command can load."""


def cache_path(run_dir: Path, target: str) -> Path:
    """Where a run's rollout of its skills on `target` is kept."""
    return run_dir / f"skills-on-{target}.csv"


def rollout(run_dir: Path, target: str, episodes: int = EPISODES, seed: int = 0) -> pd.DataFrame:
    """One row per skill of the run's skills.pt: its greedy episodes on `target` (COLUMNS)."""
    import torch

    from slidebench.envs.registry import make_env
    from slidebench.loop import env_info
    from slidebench.run import method_factory

    problem = input_problem(run_dir, target)
    if problem:
        raise NotASkillRun(f"{run_dir}: {problem}")
    cfg = {**yaml.safe_load((run_dir / "config.yaml").read_text()),
           "compile": False}                       # a rollout: nothing to gain
    env = make_env(target, seed=seed)
    info = env_info(env)
    method = method_factory(cfg)(info)
    policy, n_skills = getattr(method, "skills", None), getattr(method, "n_skills", None)
    if policy is None or n_skills is None:
        raise NotASkillRun(f"{run_dir}: method {cfg['method']['name']!r} has no skills")
    method.load_skills(torch.load(run_dir / "skills.pt", map_location="cpu", weights_only=False))
    layout = info.layout
    rows = []
    for z in range(n_skills):
        env = make_env(target, seed=seed)         # the same initial states for every skill
        returns, moved, lowest = [], [], []
        for _ in range(episodes):
            timestep = env.reset()
            start = timestep.observation["objects"][:, :2].copy()
            present = timestep.observation["object_mask"] > 0
            total, low = 0.0, float(timestep.observation["gripper"][2])
            while not timestep.last():
                action = policy.act(layout.flatten(timestep.observation), z, deterministic=True)
                timestep = env.step(action)
                total += float(timestep.reward)
                low = min(low, float(timestep.observation["gripper"][2]))
            shift = np.linalg.norm(timestep.observation["objects"][:, :2] - start, axis=-1)
            returns.append(total)
            moved.append(bool((shift[present] > MOVED).any()))
            lowest.append(low)
        rows.append({"skill": z, "mean_return": float(np.mean(returns)),
                     "std_return": float(np.std(returns)), "moved_share": float(np.mean(moved)),
                     "lowest_tip": float(np.median(lowest)), "episodes": episodes, "seed": seed,
                     "target": target, "fingerprint": env_fingerprint()})
    return pd.DataFrame(rows, columns=list(COLUMNS))


def cached(run_dir: Path, target: str, episodes: int | None = None,
           seed: int | None = None) -> pd.DataFrame | None:
    """The run's cached rollout on `target` (None when absent, or made with other episodes, seed
    or env code than asked)."""
    path = cache_path(run_dir, target)
    if not path.is_file():
        return None
    table = pd.read_csv(path, dtype={"fingerprint": str})
    if episodes is not None and not (table["episodes"] == episodes).all():
        return None
    if seed is not None and not (table["seed"] == seed).all():
        return None
    if not (table["fingerprint"] == env_fingerprint()).all():
        return None
    return table


def input_problem(run_dir: Path, target: str) -> str | None:
    """Why `run_dir`'s skills cannot be rolled out on `target` (None when they can)."""
    from slidebench.envs.registry import family_of

    if not (run_dir / "config.yaml").is_file() or not (run_dir / "skills.pt").is_file():
        return "needs config.yaml and skills.pt (a complete pre-training run)"
    family = family_of(str(yaml.safe_load((run_dir / "config.yaml").read_text())["task"]))
    if family != family_of(target):
        return f"its skills are {family}'s; --target must be one of {family}'s targets, got {target!r}"
    return None


def method_of(run_dir: Path) -> str:
    """The run's method name, from its config.yaml."""
    return str(yaml.safe_load((run_dir / "config.yaml").read_text())["method"]["name"])


def label(run_dir: Path) -> str:
    """A run's panel title: its method and where it pre-trained (the run directory's family)."""
    from slidebench.envs.registry import family_of

    task = str(yaml.safe_load((run_dir / "config.yaml").read_text())["task"])
    return f"{method_label(method_of(run_dir))}, {family_of(task)} pre-training"


def summary_line(table: pd.DataFrame, method: str, oracle: float | None) -> str:
    """One sentence on a run's skills alone on a target, for REPORT.md."""
    best = table.loc[table["mean_return"].idxmax()]
    share = f" ({best['mean_return'] / oracle:.1%} of the oracle's {oracle:.2f})" if oracle else ""
    movers = int((table["moved_share"] > 0).sum())
    return (f"- each of {method_label(method)}'s {len(table)} skills alone on "
            f"{table['target'].iloc[0]} (greedy, no pi_h, {int(table['episodes'].iloc[0])} "
            f"episodes each; `{NAME}`): best skill {best['mean_return']:.3f}{share}, mean over "
            f"skills {table['mean_return'].mean():.4f}; {movers} of {len(table)} skills moved an "
            f"object in any episode, in {table['moved_share'].mean():.1%} of all episodes; the "
            f"fingertip's lowest point {table['lowest_tip'].median() * 100:.1f} cm (median over "
            "skills)")


def draw(tables: Sequence[tuple[str, pd.DataFrame]], target: str,
         oracle: float | None) -> Figure:
    """One column per run, its skills best first: the mean return against the oracle (top), and
    the share of episodes that moved an object (bottom)."""
    fig = Figure(figsize=(4.2 * len(tables), 5.6), layout="constrained")
    axes = fig.subplots(2, len(tables), squeeze=False, sharex=True)
    for col, (label, table) in enumerate(tables):
        ranked = table.sort_values("mean_return", ascending=False, kind="stable")
        top, bottom = axes[0][col], axes[1][col]
        x = np.arange(len(ranked))
        top.bar(x, ranked["mean_return"], width=0.9, color="C0")
        if oracle is not None:
            top.axhline(oracle, label="oracle", **ORACLE_STYLE)
            top.legend(fontsize=8)
        top.axhline(0.0, color="0.5", linewidth=0.8)
        top.set_title(label, fontsize=9)
        top.set_ylabel("mean return")
        bottom.bar(x, ranked["moved_share"], width=0.9, color="C1")
        bottom.set_ylim(0.0, 1.0)
        bottom.yaxis.set_major_formatter(PercentFormatter(1.0))
        bottom.set_ylabel("episodes that moved an object")
        bottom.set_xlabel("skills, best return first")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    fig.suptitle(f"{target}: each pre-trained skill alone (greedy, no pi_h)")
    return fig


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures skills RUN_DIR... [--target T] ...`."""
    p = argparse.ArgumentParser(prog=f"{PROG} {NAME}", description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR",
                   help="pre-training run directories with a skills.pt (SLIDE, Uniform, DIAYN, DADS)")
    p.add_argument("--target", default="PushEnv-A", choices=TARGETS,
                   help="target task (default: %(default)s)")
    p.add_argument("--episodes", type=int, default=EPISODES,
                   help="greedy episodes per skill (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="env seed (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("."), help="output folder (default: .)")
    p.add_argument("--if-stale", action="store_true",
                   help="reuse a run's cached rollout made with the same episodes, seed and env code")
    args = p.parse_args(argv)
    if args.episodes < 1:
        print(f"{NAME}: error: --episodes: got {args.episodes}, expected a positive number",
              file=sys.stderr)
        return 2
    for run_dir in args.run_dirs:       # every input checked before any rollout
        problem = input_problem(run_dir, args.target)
        if problem:
            print(f"{NAME}: error: {run_dir}: {problem}", file=sys.stderr)
            return 2
    tables, written = [], []
    for run_dir in args.run_dirs:
        table = cached(run_dir, args.target, args.episodes, args.seed) if args.if_stale else None
        if table is None:
            written.append(cache_path(run_dir, args.target))
            try:
                table = rollout(run_dir, args.target, args.episodes, args.seed)
            except NotASkillRun as err:
                print(f"{NAME}: error: {err}", file=sys.stderr)
                return 2
            table.to_csv(cache_path(run_dir, args.target), index=False, float_format="%.6g")
        tables.append((label(run_dir), table))
    oracle_table = read_oracle(args.run_dirs[0])
    oracle = (float(oracle_table.loc[args.target, "oracle_return"])
              if oracle_table is not None and args.target in oracle_table.index else None)
    paths = save(draw(tables, args.target, oracle), args.out, f"{NAME}-{args.target}")
    print("wrote " + ", ".join(map(str, [*paths, *written])))
    return 0
