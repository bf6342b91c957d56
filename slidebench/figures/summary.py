"""From results to the tables the profile figure and the report share: the `stats` command.

One path for every statistic: the long results frame -> complete expected runs -> one final return
per run (`stats.final_returns`) -> oracle-normalised (`stats.normalise`) -> score matrices
`{method: array[seeds, tasks]}` -> IQM / mean with CIs, P(SLIDE > baseline) with CIs.
`python -m slidebench.figures stats` writes paper/stats.csv and prints the tables.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from slidebench.figures import data, stats
from slidebench.figures.data import COMPARISON, MissingRun
from slidebench.figures.plotting import method_label, parse

OURS = "slide"


def final_scores(frame: pd.DataFrame, oracle: pd.DataFrame, expected: pd.DataFrame, *,
                 allow_missing: bool = False, root: str | Path | None = None,
                 last_k: int = stats.LAST_K) -> tuple[pd.DataFrame, list[MissingRun]]:
    """Per complete expected run: final_return and normalised_return (RUN_KEYS columns too), and
    the missing runs (raises MissingRunsError for them unless `allow_missing`)."""
    rows, missing = data.complete_runs(frame[frame["sweep"].isin(set(expected["sweep"]))], expected,
                                       allow_missing=allow_missing, root=root)
    final = stats.final_returns(rows, last_k)
    return stats.normalise(final, oracle["oracle_return"].to_dict()), missing


def comparison_tables(final: pd.DataFrame, **kw: Any) -> dict[str, pd.DataFrame]:
    """The comparison sweep's statistics: `aggregates` (IQM, mean per method), `improvement`
    (P(SLIDE > method)) and `per_task` (mean, std, n of raw final return per method and task)."""
    comp = final[final["sweep"] == COMPARISON]
    methods = [m for m in data.METHODS if m in set(comp["method"])]
    methods += [m for m in dict.fromkeys(comp["method"]) if m not in methods]
    scores = stats.score_matrices(comp, by="method", keys=methods)
    tables = {"aggregates": stats.aggregates(scores, **kw)}
    tables["improvement"] = (stats.improvement_table(scores, OURS, **kw) if OURS in scores
                             else pd.DataFrame(columns=["key", "point", "low", "high"]))
    tables["per_task"] = (comp.groupby(["task", "method"])["final_return"]
                          .agg(mean="mean", std="std", n="count").reset_index())
    return tables


def to_long(tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The tables as one long CSV-able frame: table, key, metric, point, low, high."""
    agg = tables["aggregates"].assign(table="aggregate")
    imp = tables["improvement"].assign(table="probability_of_improvement", metric=f"P({OURS} > key)")
    return pd.concat([agg, imp], ignore_index=True)[["table", "key", "metric", "point", "low", "high"]]


def markdown(tables: dict[str, pd.DataFrame]) -> str:
    """The aggregate and improvement tables as markdown (for the terminal and REPORT.md)."""
    lines = ["| method | IQM [95% CI] | mean [95% CI] | P(SLIDE > method) [95% CI] |",
             "|---|---|---|---|"]
    agg = tables["aggregates"].set_index(["key", "metric"])
    imp = tables["improvement"].set_index("key")
    for key in dict.fromkeys(tables["aggregates"]["key"]):
        cells = []
        for metric in ("IQM", "mean"):
            r = agg.loc[(key, metric)]
            cells.append(f"{r.point:.3f} [{r.low:.3f}, {r.high:.3f}]")
        if key in imp.index:
            r = imp.loc[key]
            cells.append(f"{r.point:.2f} [{r.low:.2f}, {r.high:.2f}]")
        else:
            cells.append("—")
        lines.append(f"| {method_label(key)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures stats`: paper/stats.csv and the tables on stdout."""
    args = parse("stats", __doc__.splitlines()[0], argv)
    frame = data.load_results(args.results)
    final, _missing = final_scores(frame, data.require_oracle(args.results),
                                   data.expected_grid(COMPARISON, args.sweeps),
                                   allow_missing=args.allow_missing, root=args.results)
    tables = comparison_tables(final)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "stats.csv"
    to_long(tables).to_csv(path, index=False, float_format="%.6g")
    print("Oracle-normalised final return (comparison sweep), stratified bootstrap 95% CIs:\n")
    print(markdown(tables))
    print(f"\nwrote {path}")
    return 0
