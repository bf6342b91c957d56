"""slidebench.figures.stats against hand-computed values, rliable's definitions and a manual bootstrap."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from slidebench.figures import stats
from slidebench.figures.stats import Interval


def _frame(values: dict[tuple[str, int], list[float]], task: str = "PushEnv-A") -> pd.DataFrame:
    rows = []
    for (method, seed), returns in values.items():
        for i, r in enumerate(returns):
            rows.append(("comparison", method, task, "default", seed, 1000 * i, r, 0.0, "complete"))
    return pd.DataFrame(rows, columns=["sweep", "method", "task", "variant", "seed", "iteration",
                                       "average_return", "std_return", "status"])


def test_final_return_is_the_mean_of_the_last_k_evaluations_by_iteration() -> None:
    frame = _frame({("slide", 0): [0.0, 1.0, 2.0, 3.0, 10.0], ("sac", 0): [5.0, 7.0]})
    shuffled = frame.sample(frac=1.0, random_state=0)         # row order must not matter
    final = stats.final_returns(shuffled, last_k=3).set_index("method")
    assert final.loc["slide", "final_return"] == pytest.approx((2 + 3 + 10) / 3)
    assert final.loc["sac", "final_return"] == pytest.approx(6.0)      # fewer than k: all of them
    assert final.loc["slide", "evaluations"] == 5
    assert stats.final_returns(frame, last_k=1).set_index("method").loc["slide", "final_return"] == 10.0
    assert stats.LAST_K == 3
    with pytest.raises(ValueError, match="last_k"):
        stats.final_returns(frame, last_k=0)


def test_normalise_divides_by_the_oracle_and_refuses_what_it_cannot() -> None:
    final = stats.final_returns(_frame({("slide", 0): [1.0, 2.0, 2.0, 2.0]}))
    assert stats.normalise(final, {"PushEnv-A": 4.0})["normalised_return"].iloc[0] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="PushEnv-A"):
        stats.normalise(final, {"PushEnv-B": 1.0})
    with pytest.raises(ValueError, match="positive"):
        stats.normalise(final, {"PushEnv-A": 0.0})


def test_score_matrices_are_seeds_by_tasks_with_nan_for_missing_runs() -> None:
    final = pd.DataFrame({"method": ["a", "a", "a", "b"], "task": ["T1", "T2", "T1", "T1"],
                          "seed": [0, 0, 1, 0], "normalised_return": [1.0, 2.0, 3.0, 4.0]})
    m = stats.score_matrices(final, tasks=["T1", "T2"])
    np.testing.assert_array_equal(m["a"], [[1.0, 2.0], [3.0, np.nan]])
    np.testing.assert_array_equal(m["b"], [[4.0, np.nan], [np.nan, np.nan]])


def test_iqm_and_mean_match_hand_computed_values() -> None:
    assert stats.iqm(np.arange(1.0, 9.0).reshape(4, 2)) == pytest.approx(4.5)      # mean of 3,4,5,6
    assert stats.iqm(np.array([[1.0], [2.0], [3.0], [4.0], [100.0]])) == pytest.approx(3.0)  # 2,3,4
    # mean: each task's mean over its runs, then over tasks; the missing run is skipped
    assert stats.mean_score(np.array([[1.0, 10.0], [3.0, np.nan]])) == pytest.approx((2.0 + 10.0) / 2)


def test_probability_of_improvement_hand_values() -> None:
    x, y = np.array([[5.0], [6.0], [7.0]]), np.array([[1.0], [2.0]])
    assert stats.probability_of_improvement(x, y) == 1.0
    assert stats.probability_of_improvement(y, x) == 0.0
    assert stats.probability_of_improvement(x, x) == 0.5
    assert stats.probability_of_improvement(np.array([[1.0], [3.0]]), np.array([[2.0]])) == 0.5
    assert stats.probability_of_improvement(np.array([[1.0], [2.0]]), np.array([[2.0]])) == 0.25  # a tie
    # a return that is zero up to float rounding ties with an exact zero
    assert stats.probability_of_improvement(np.array([[2.8e-17], [0.0]]), np.array([[0.0]])) == 0.5
    # averaged over tasks: task 1 certain, task 2 impossible
    two = stats.probability_of_improvement(np.array([[5.0, 0.0]]), np.array([[1.0, 9.0]]))
    assert two == pytest.approx(0.5)
    with pytest.raises(ValueError, match="tasks"):
        stats.probability_of_improvement(np.ones((2, 2)), np.ones((2, 3)))


def test_bootstrap_interval_contains_the_point_and_is_deterministic_with_a_seed() -> None:
    rng = np.random.default_rng(3)
    scores = rng.normal(0.5, 0.2, size=(5, 6))
    a = stats.iqm_interval(scores, seed=1)
    assert a.low <= a.point <= a.high and a.low < a.high
    assert stats.iqm_interval(scores, seed=1) == a
    assert stats.iqm_interval(scores, seed=2) != a
    m = stats.mean_interval(scores, seed=1)
    assert m.low <= m.point <= m.high
    assert m.point == pytest.approx(scores.mean())


def test_stratified_bootstrap_matches_a_manual_one() -> None:
    """Runs are resampled within each task: compare with a plain numpy implementation."""
    rng = np.random.default_rng(0)
    scores = rng.normal(size=(5, 3)) + np.array([0.0, 1.0, 2.0])
    iv = stats.mean_interval(scores, reps=20_000, seed=0)
    idx = rng.integers(0, 5, size=(20_000, 5, 3))
    resampled = np.take_along_axis(np.broadcast_to(scores, idx.shape), idx, axis=1)
    manual = np.percentile(resampled.mean(axis=(1, 2)), [2.5, 97.5])
    assert iv.low == pytest.approx(manual[0], abs=0.03)
    assert iv.high == pytest.approx(manual[1], abs=0.03)


def test_separated_samples_give_improvement_near_one_with_a_tight_interval() -> None:
    x = np.array([[10.0, 11.0], [10.5, 11.5], [11.0, 12.0], [10.2, 11.2], [10.8, 11.8]])
    iv = stats.poi_interval(x, x - 9.0, seed=0)
    assert iv.point == 1.0 and iv.low == 1.0 and iv.high == 1.0
    d = stats.difference_interval(x, x - 9.0, seed=0)
    assert d.point == pytest.approx(9.0) and 8.0 < d.low < 9.0 < d.high < 10.0 and d.above(0.0)
    overlap = stats.poi_interval(x, x - 0.1, seed=0)
    assert 0.5 < overlap.point < 1.0 and overlap.low < overlap.point < overlap.high + 1e-12


def test_one_run_per_task_has_a_point_but_no_interval() -> None:
    iv = stats.mean_interval(np.array([[1.0, 2.0]]))
    assert iv.point == pytest.approx(1.5) and np.isnan(iv.low) and np.isnan(iv.high)
    assert not iv.above(0.0) and not iv.below(10.0)            # NaN bounds never decide anything
    empty = stats.mean_interval(np.full((2, 1), np.nan))
    assert np.isnan(empty.point)


def test_performance_profile_fractions_and_bands() -> None:
    scores = {"a": np.array([[0.1, 0.2], [0.6, 0.9]]), "b": np.array([[0.0, 0.0], [0.0, 0.0]])}
    taus = np.array([0.0, 0.15, 0.5, 0.95])
    prof = stats.performance_profile(scores, taus, reps=500, seed=0)
    a = prof[prof["key"] == "a"]
    # per task: T1 has 0.1, 0.6; T2 has 0.2, 0.9 -> fraction above tau, averaged over tasks
    np.testing.assert_allclose(a["fraction"], [1.0, 0.75, 0.5, 0.0])
    assert (a["low"] <= a["fraction"] + 1e-12).all() and (a["fraction"] <= a["high"] + 1e-12).all()
    np.testing.assert_allclose(prof[prof["key"] == "b"]["fraction"], [0.0, 0.0, 0.0, 0.0])
    grid = stats.profile_taus(scores, points=11)
    assert grid[0] == 0.0 and grid[-1] == 1.0 and len(grid) == 11


def test_tables_have_one_row_per_method_and_metric() -> None:
    rng = np.random.default_rng(0)
    scores = {"slide": rng.normal(1.0, 0.1, (5, 2)), "sac": rng.normal(0.0, 0.1, (5, 2))}
    agg = stats.aggregates(scores, reps=500)
    assert list(agg["key"]) == ["slide", "slide", "sac", "sac"]
    assert list(agg["metric"]) == ["IQM", "mean", "IQM", "mean"]
    imp = stats.improvement_table(scores, "slide", reps=500)
    assert list(imp["key"]) == ["sac"] and imp["point"].iloc[0] == 1.0


def test_interval_comparisons() -> None:
    assert Interval(1.0, 0.5, 1.5).above(0.0) and not Interval(1.0, -0.5, 1.5).above(0.0)
    assert Interval(-1.0, -1.5, -0.5).below(0.0) and not Interval(0.0, -1.0, 1.0).below(0.0)


def test_point_estimates_agree_with_rliable() -> None:
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(7)
    x, y = rng.normal(size=(5, 6)), rng.normal(0.3, 1.0, size=(5, 6))
    assert stats.iqm(x) == pytest.approx(float(metrics.aggregate_iqm(x)))
    assert stats.mean_score(x) == pytest.approx(float(metrics.aggregate_mean(x)))
    assert stats.probability_of_improvement(y, x) == pytest.approx(
        float(metrics.probability_of_improvement(y, x)))
