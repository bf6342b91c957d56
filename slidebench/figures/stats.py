"""Statistics of final returns, as pure functions (no files, no plotting, no global RNG state).

Definitions follow rliable (Agarwal et al., "Deep RL at the edge of the statistical precipice",
NeurIPS 2021) and its data shape: a score matrix `array[runs, tasks]` per method (here NaN where a
run is missing, so a task may hold fewer runs than another).

- Final return of a run: the mean `average_return` of its last `LAST_K = 3` evaluations. One
  evaluation is noisy (the paper evaluates 50 episodes, our mini scale 10); three consecutive ones
  cover the last 20k of 800k target iterations at the paper's scale, so the number is still "at
  convergence" in the paper's sense while a single lucky or unlucky evaluation moves it by a third
  as much. At `mini` (5k target iterations, evaluated every 1k) they are the evaluations at 3k, 4k
  and 5k: the second half of training, not its converged end.
- Oracle-normalised return: final return / the scripted oracle's mean return on the same target
  (results/oracle.csv), so 1 means "as good as the oracle" and tasks of different reward scales
  can be aggregated.
- IQM: the 25%-trimmed mean over all runs and tasks pooled (`scipy.stats.trim_mean(x, 0.25)`,
  exactly rliable's `aggregate_iqm`); mean: the mean over tasks of each task's mean over runs
  (rliable's `aggregate_mean`).
- Probability of improvement P(X > Y): per task, the share of (run of X, run of Y) pairs where X
  scores higher, ties counting one half (the Mann-Whitney U statistic over n*m, rliable's
  definition), averaged over tasks. Scores closer than `TIE_TOLERANCE` tie: a return that is zero
  up to float rounding (sums of rewards leave residues of 1e-17) must not beat an exact zero.
- Performance profile: per threshold tau, the fraction of runs whose score exceeds tau (averaged
  over tasks, so each task weighs the same when runs are missing).
- 95% confidence intervals: percentile stratified bootstrap, runs resampled with replacement
  independently within each task (for P(X > Y): within each task and each method).

Library: the bootstrap is `scipy.stats.bootstrap` (multi-sample, one sample per task, which is
exactly rliable's stratified bootstrap over runs), not rliable 1.2.0 itself, because
(1) rliable's `StratifiedBootstrap.update_indices` draws from numpy's *global* RNG
(`np.random.choice`), so its `random_state` argument does not make an interval reproducible and
determinism would need a global seed, a side effect in what should be a pure function; scipy takes
an explicit `rng`; (2) scipy is a core dependency, while rliable (and its `arch`, `absl`) is only the
optional `stats` extra, and the figures must work from a plain install; (3) scipy's bootstrap is
vectorised (10^4 resamples in milliseconds) where arch loops in Python; (4) it handles tasks with
unequal run counts (missing runs under --allow-missing), which rliable's rectangular arrays do not.
The point estimates are rliable's definitions, and tests/test_stats.py checks them against rliable
where it is installed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import scipy.stats

from slidebench.figures.data import RUN_KEYS

LAST_K = 3
REPS = 10_000          # bootstrap resamples (rliable uses 50k for intervals, 2k for profiles)
CONFIDENCE = 0.95
SEED = 0
TIE_TOLERANCE = 1e-9
"""Normalised scores closer than this are equal (float residues are not differences)."""

ScoreDict = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval (`low`, `high`; NaN when it cannot be had)."""

    point: float
    low: float
    high: float

    def above(self, value: float) -> bool:
        """The whole interval lies above `value` (NaN bounds never count)."""
        return bool(self.low > value)

    def below(self, value: float) -> bool:
        """The whole interval lies below `value`."""
        return bool(self.high < value)

    def __str__(self) -> str:
        return f"{self.point:.3f} [{self.low:.3f}, {self.high:.3f}]"


# ---------------------------------------------------------------------------------------------
# From the long results frame to score matrices


def final_returns(frame: pd.DataFrame, last_k: int = LAST_K) -> pd.DataFrame:
    """One row per run (RUN_KEYS): `final_return`, the mean average_return of its last `last_k`
    evaluations by iteration, and `evaluations`, how many it had."""
    if last_k < 1:
        raise ValueError(f"last_k must be at least 1, got {last_k}")
    keys = list(RUN_KEYS)
    if frame.empty:
        return pd.DataFrame(columns=[*keys, "final_return", "evaluations"])
    ordered = frame.sort_values([*keys, "iteration"], kind="stable")
    grouped = ordered.groupby(keys, sort=False)
    tail = grouped.tail(last_k).groupby(keys, sort=False)["average_return"].mean()
    count = grouped["average_return"].size()
    out = pd.DataFrame({"final_return": tail, "evaluations": count}).reset_index()
    out["seed"] = out["seed"].astype(int)
    return out


def normalise(final: pd.DataFrame, oracle: Mapping[str, float]) -> pd.DataFrame:
    """`final` with `normalised_return` = final_return / the oracle's mean return on the run's task."""
    tasks = sorted(set(final["task"]))
    lacking = [t for t in tasks if t not in oracle]
    if lacking:
        raise ValueError(f"no oracle return for task(s) {', '.join(lacking)}")
    bad = [t for t in tasks if not oracle[t] > 0]
    if bad:
        raise ValueError(f"oracle return must be positive to normalise by it; task(s) {', '.join(bad)}")
    out = final.copy()
    out["normalised_return"] = out["final_return"] / out["task"].map(lambda t: float(oracle[t]))
    return out


def score_matrices(final: pd.DataFrame, *, by: str = "method", value: str = "normalised_return",
                   tasks: Sequence[str] | None = None,
                   keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """rliable's data shape: `{key: array[runs, tasks]}` of `value`, one row per seed (sorted),
    NaN where a key lacks that seed on that task. `by` is the column that names the compared
    things ("method" for the comparison sweep, "variant" for an ablation)."""
    tasks = list(tasks) if tasks is not None else sorted(set(final["task"]))
    keys = list(keys) if keys is not None else list(dict.fromkeys(final[by]))
    seeds = sorted(set(final["seed"].astype(int)))
    out = {}
    for key in keys:
        sub = final[final[by] == key]
        table = sub.pivot_table(index="seed", columns="task", values=value, aggfunc="mean")
        out[key] = table.reindex(index=seeds, columns=tasks).to_numpy(dtype=float)
    return out


# ---------------------------------------------------------------------------------------------
# Point estimates (each also works batched over leading axes: the bootstrap calls them so)


def _columns(scores: np.ndarray) -> list[np.ndarray]:
    """A score matrix's tasks as separate samples of their finite values (missing runs dropped)."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim == 1:
        scores = scores[:, None]
    return [col[np.isfinite(col)] for col in scores.T]


def _iqm(*cols: np.ndarray, axis: int = -1) -> np.ndarray:
    return scipy.stats.trim_mean(np.concatenate(cols, axis=-1), 0.25, axis=-1)


def _mean(*cols: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean([c.mean(axis=-1) for c in cols], axis=0)


def _poi(n_tasks: int) -> Callable[..., np.ndarray]:
    def statistic(*cols: np.ndarray, axis: int = -1) -> np.ndarray:
        xs, ys = cols[:n_tasks], cols[n_tasks:]
        gaps = [x[..., :, None] - y[..., None, :] for x, y in zip(xs, ys, strict=True)]
        per_task = [((gap > TIE_TOLERANCE) + 0.5 * (np.abs(gap) <= TIE_TOLERANCE)).mean(axis=(-1, -2))
                    for gap in gaps]
        return np.mean(per_task, axis=0)
    return statistic


def _difference(n_tasks: int) -> Callable[..., np.ndarray]:
    def statistic(*cols: np.ndarray, axis: int = -1) -> np.ndarray:
        return _mean(*cols[:n_tasks]) - _mean(*cols[n_tasks:])
    return statistic


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of a score matrix `[runs, tasks]` (all finite scores pooled)."""
    return float(_iqm(*_columns(scores)))


def mean_score(scores: np.ndarray) -> float:
    """Mean over tasks of each task's mean over its runs."""
    return float(_mean(*_columns(scores)))


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) averaged over tasks, from score matrices `[runs_x, tasks]`, `[runs_y, tasks]`."""
    cx, cy = _columns(x), _columns(y)
    _same_tasks(cx, cy)
    return float(_poi(len(cx))(*cx, *cy))


def mean_difference(x: np.ndarray, y: np.ndarray) -> float:
    """mean_score(x) - mean_score(y): by how much X's task-averaged mean exceeds Y's."""
    return mean_score(x) - mean_score(y)


def _same_tasks(cx: Sequence[np.ndarray], cy: Sequence[np.ndarray]) -> None:
    if len(cx) != len(cy):
        raise ValueError(f"score matrices cover different numbers of tasks: {len(cx)} and {len(cy)}")


# ---------------------------------------------------------------------------------------------
# Stratified bootstrap


def bootstrap(samples: Sequence[np.ndarray], statistic: Callable[..., np.ndarray], *, reps: int = REPS,
              confidence: float = CONFIDENCE, seed: int = SEED) -> Interval:
    """Percentile bootstrap CI of `statistic(*samples)`, each sample resampled independently
    (that is the stratification). The interval is NaN when a sample has under two values (one run
    cannot show its spread); the point estimate still stands."""
    samples = [np.asarray(s, dtype=float) for s in samples]
    if any(s.size == 0 for s in samples):
        return Interval(float("nan"), float("nan"), float("nan"))
    point = float(statistic(*samples))
    if any(s.size < 2 for s in samples):
        return Interval(point, float("nan"), float("nan"))
    result = scipy.stats.bootstrap(tuple(samples), statistic, n_resamples=reps, vectorized=True, axis=-1,
                                   confidence_level=confidence, method="percentile",
                                   rng=np.random.default_rng(seed))
    low, high = result.confidence_interval
    return Interval(point, float(low), float(high))


def iqm_interval(scores: np.ndarray, **kw: Any) -> Interval:
    """IQM of a score matrix with its stratified bootstrap CI (`reps`, `confidence`, `seed`)."""
    return bootstrap(_columns(scores), _iqm, **kw)


def mean_interval(scores: np.ndarray, **kw: Any) -> Interval:
    """Task-averaged mean of a score matrix with its stratified bootstrap CI."""
    return bootstrap(_columns(scores), _mean, **kw)


def poi_interval(x: np.ndarray, y: np.ndarray, **kw: Any) -> Interval:
    """P(X > Y) with its CI, runs of X and of Y resampled independently within each task."""
    cx, cy = _columns(x), _columns(y)
    _same_tasks(cx, cy)
    return bootstrap([*cx, *cy], _poi(len(cx)), **kw)


def difference_interval(x: np.ndarray, y: np.ndarray, **kw: Any) -> Interval:
    """mean_score(x) - mean_score(y) with its CI (X's and Y's runs resampled independently)."""
    cx, cy = _columns(x), _columns(y)
    _same_tasks(cx, cy)
    return bootstrap([*cx, *cy], _difference(len(cx)), **kw)


def aggregates(scores: ScoreDict, **kw: Any) -> pd.DataFrame:
    """IQM and mean with CIs per key: columns key, metric, point, low, high."""
    rows = []
    for key, matrix in scores.items():
        for metric, fn in (("IQM", iqm_interval), ("mean", mean_interval)):
            iv = fn(matrix, **kw)
            rows.append({"key": key, "metric": metric, "point": iv.point, "low": iv.low, "high": iv.high})
    return pd.DataFrame(rows, columns=["key", "metric", "point", "low", "high"])


def improvement_table(scores: ScoreDict, ours: str, **kw: Any) -> pd.DataFrame:
    """P(ours > each other key) with CIs: columns key, point, low, high."""
    rows = []
    for key, matrix in scores.items():
        if key == ours:
            continue
        iv = poi_interval(scores[ours], matrix, **kw)
        rows.append({"key": key, "point": iv.point, "low": iv.low, "high": iv.high})
    return pd.DataFrame(rows, columns=["key", "point", "low", "high"])


def profile_taus(scores: ScoreDict, points: int = 101) -> np.ndarray:
    """A threshold grid for performance profiles: from min(0, lowest score) to max(1, highest
    score), so the oracle's level (1) is always on the axis."""
    finite = np.concatenate([m[np.isfinite(m)] for m in scores.values()] or [np.zeros(0)])
    if finite.size == 0:
        return np.linspace(0.0, 1.0, points)
    lo, hi = min(0.0, float(finite.min())), max(1.0, float(finite.max()))
    return np.linspace(lo, hi, points)


def performance_profile(scores: ScoreDict, taus: np.ndarray, *, reps: int = 2000,
                        confidence: float = CONFIDENCE, seed: int = SEED) -> pd.DataFrame:
    """Fraction of runs scoring above each tau, with CIs: columns key, tau, fraction, low, high."""
    taus = np.asarray(taus, dtype=float)

    def statistic(*cols: np.ndarray, axis: int = -1) -> np.ndarray:
        per_task = [(c[..., None, :] > taus[:, None]).mean(axis=-1) for c in cols]
        return np.moveaxis(np.mean(per_task, axis=0), -1, 0)   # (taus, *batch): scipy's layout

    frames = []
    for key, matrix in scores.items():
        cols = _columns(matrix)
        if any(c.size == 0 for c in cols):
            fraction = low = high = np.full(taus.shape, np.nan)
        else:
            fraction = statistic(*cols)
            if any(c.size < 2 for c in cols):
                low = high = np.full(taus.shape, np.nan)
            else:
                result = scipy.stats.bootstrap(tuple(cols), statistic, n_resamples=reps, vectorized=True,
                                               axis=-1, confidence_level=confidence, method="percentile",
                                               rng=np.random.default_rng(seed))
                low, high = result.confidence_interval
        frames.append(pd.DataFrame({"key": key, "tau": taus, "fraction": fraction, "low": low, "high": high}))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["key", "tau", "fraction", "low", "high"])
