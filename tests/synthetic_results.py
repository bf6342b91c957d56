"""Synthetic results in the contract's shape: the figures' and the report's test fixture.

`synthetic_frame` builds the long DataFrame `slidebench.results.load` returns, with learning
curves whose final levels follow the paper's claims (so the report's verdicts come out
"reproduced") or any levels passed in; `write_tree` writes the same data as run directories
(eval.csv, status.json, config.yaml), the layout the results loader reads.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from slidebench.figures.data import (
    ABLATION_TASK,
    ABLATIONS,
    COLUMNS,
    COMPARISON,
    DEFAULT_VARIANT,
    METHODS,
    SEEDS,
    TARGETS,
)

# Final levels as fractions of the oracle's return, shaped like the paper's claims.
PAPER_LIKE_METHODS = {"slide": 0.8, "sac": 0.3, "hrl": 0.25, "diayn": 0.2, "dads": 0.2, "uniform": 0.35}
PAPER_LIKE_SAC_SINGLE_MODE = 0.7
PAPER_LIKE_VARIANTS = {
    "full": 0.8, "no_inter_skill_diversity": 0.65, "no_intra_skill_diversity": 0.5, "no_feasibility": 0.6,
    "K1": 0.3, "K4": 0.5, "K16": 0.65, "K64": 0.8, "K256": 0.6,
    "H1": 0.4, "H2": 0.65, "H3": 0.8, "H4": 0.6, "H5": 0.45,
}
ORACLE = {"PushEnv-A": 2.6, "PushEnv-B": 0.8, "PushEnv-C": 3.0, "TidyEnv-A": 1.6, "TidyEnv-B": 1.0,
          "TidyEnv-C": 1.8}


def oracle_table(values: Mapping[str, float] = ORACLE) -> pd.DataFrame:
    """An oracle table as results/oracle.csv holds it, indexed by task."""
    return pd.DataFrame({"task": list(values), "episodes": 50, "seed": 0,
                         "oracle_return": list(values.values()), "oracle_std": 0.1,
                         "random_return": 0.0, "random_std": 0.05}).set_index("task")


def _curve(level: float, iterations: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    shape = 1.0 - np.exp(-3.0 * iterations / max(1, iterations.max()))
    return level * shape + rng.normal(0.0, noise, iterations.shape)


def synthetic_frame(*, seeds: Sequence[int] = SEEDS, iterations: Sequence[int] = tuple(range(0, 10001, 1000)),
                    method_levels: Mapping[str, float] | None = None,
                    sac_single_mode: float = PAPER_LIKE_SAC_SINGLE_MODE,
                    variant_levels: Mapping[str, float] | None = None, tasks: Sequence[str] = TARGETS,
                    sweeps: Sequence[str] = (COMPARISON, *ABLATIONS), noise: float = 0.02,
                    oracle: Mapping[str, float] = ORACLE, seed: int = 0) -> pd.DataFrame:
    """The long results frame (`COLUMNS`) for the given sweeps; levels are fractions of the oracle."""
    method_levels = dict(PAPER_LIKE_METHODS if method_levels is None else method_levels)
    variant_levels = dict(PAPER_LIKE_VARIANTS if variant_levels is None else variant_levels)
    rng = np.random.default_rng(seed)
    its = np.asarray(iterations)
    rows = []

    def add(sweep: str, method: str, task: str, variant: str, level: float) -> None:
        for s in seeds:
            values = _curve(level * oracle[task], its, rng, noise * oracle[task])
            for it, v in zip(its, values, strict=True):
                rows.append((sweep, method, task, variant, int(s), int(it), float(v), abs(float(v)) * 0.3,
                             "complete"))

    if COMPARISON in sweeps:
        for m in METHODS:
            for t in tasks:
                level = sac_single_mode if (m == "sac" and t.endswith("-B")) else method_levels[m]
                add(COMPARISON, m, t, DEFAULT_VARIANT, level)
    for sweep, variants in ABLATIONS.items():
        if sweep in sweeps:
            for v in variants:
                add(sweep, "slide", ABLATION_TASK, v, variant_levels[v])
    return pd.DataFrame(rows, columns=list(COLUMNS))


def write_tree(frame: pd.DataFrame, root: str | Path, *, seconds: float = 60.0,
               budget: Mapping[str, int] | None = None) -> Path:
    """Write `frame` as results/<sweep>/<method>/<task>/<variant>/seed<k>/ run directories."""
    root = Path(root)
    budget = dict(budget or {"pretrain_iters": 200, "target_iters": 200, "eval_every": 100,
                             "eval_episodes": 2, "checkpoint_every": 100})
    keys = ["sweep", "method", "task", "variant", "seed"]
    for (sweep, method, task, variant, seed), run in frame.groupby(keys, sort=False):
        path = root / sweep / method / task / variant / f"seed{seed}"
        path.mkdir(parents=True, exist_ok=True)
        evals = run[["iteration", "average_return", "std_return"]].assign(episodes=budget["eval_episodes"])
        evals.to_csv(path / "eval.csv", index=False)
        state = run["status"].iloc[-1]
        (path / "status.json").write_text(json.dumps({"state": state, "seconds": seconds}))
        (path / "config.yaml").write_text(yaml.safe_dump({"task": task, "seed": int(seed), "budget": budget,
                                                          "method": {"name": method}}))
    return root
