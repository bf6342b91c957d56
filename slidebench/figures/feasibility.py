"""`python -m slidebench.figures feasibility RUN_DIR... [--out DIR] [--bin N]`: how often the
skills of several pre-training runs earn reward, side by side.

The paper's feasibility term needs skills that act on the objects. On PushEnv the reward is each
object's displacement towards its goal, so an episode that leaves the objects alone returns 0 and
one that pushes them the wrong way returns less. Per bin of `--bin` iterations (50k default, a
tenth of the paper's pre-training) and per run: the share of episodes that earned any reward
(|return| > `pretraining.REWARDED`), the share whose return is positive, and the mean return.
Set side by side, SLIDE's learned g, the Uniform baseline's Uniform(W) and the partition probe
(a fixed mode of W per skill, `method.generator=partition`) say whether the skills stop touching
the objects because of the generator or whatever the tasks. One figure per family: writes
feasibility-<family>.png/.pdf and .json (the numbers drawn) to OUT (default: the current folder).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, PercentFormatter

from slidebench.figures import PROG
from slidebench.figures.plotting import kilo, method_label, save
from slidebench.figures.pretraining import REWARDED, NotAPretrainingRun, PretrainingRun, read_run

NAME = "feasibility"
BIN = 50_000
COLUMNS = {"rewarded": "episodes that earned any reward",
           "positive": "episodes with a positive return",
           "return": "mean episode return"}


def label(run: PretrainingRun) -> str:
    """A run's name in the legend and the table: the method, and where its tasks came from."""
    source = {"learned": "learned g", "uniform": "Uniform(W)",
              "partition": "a fixed mode of W per skill"}.get(run.generator, run.generator)
    return f"{method_label(run.method)}: {source}"


def trend(run: PretrainingRun, width: int = BIN) -> pd.DataFrame:
    """Per bin of `width` iterations, (k w, (k + 1) w] as in `pretraining.binned`: its upper end
    `iteration`, `episodes`, and the COLUMNS."""
    frame = run.metrics
    bins = ((frame["iteration"] - 1) // width).clip(lower=0)
    grouped = pd.DataFrame({"rewarded": frame["return"].abs() > REWARDED,
                            "positive": frame["return"] > REWARDED,
                            "return": frame["return"]}).groupby(bins)
    out = grouped.mean().astype(float)
    out.insert(0, "episodes", grouped.size())
    out.insert(0, "iteration", (out.index + 1) * width)
    return out.reset_index(drop=True)


def trends(runs: Sequence[PretrainingRun], width: int = BIN) -> pd.DataFrame:
    """`trend` of every run, long form, with its `family` and `run` label."""
    return pd.concat([trend(run, width).assign(family=run.family, run=label(run))
                      for run in runs], ignore_index=True)


def table_lines(frame: pd.DataFrame, family: str, upto: int | None = None) -> list[str]:
    """A markdown table of one family's runs: a row per run and measure, a column per bin (up
    to iteration `upto`)."""
    rows = frame[(frame["family"] == family) & ((frame["iteration"] <= upto) if upto else True)]
    bins = sorted(rows["iteration"].unique())
    out = ["| run | measure | " + " | ".join(f"≤ {kilo(b)}" for b in bins) + " |",
           "| --- | --- | " + " | ".join("---" for _ in bins) + " |"]
    for name, run in rows.groupby("run", sort=False):
        values = run.set_index("iteration")
        for column, meaning in COLUMNS.items():
            cells = [(f"{values.at[b, column]:.1%}" if column != "return"
                      else f"{values.at[b, column]:+.4f}") if b in values.index else "–"
                     for b in bins]
            out.append(f"| {name} | {meaning} | " + " | ".join(cells) + " |")
    return out


def draw(frame: pd.DataFrame, family: str, width: int = BIN) -> Figure:
    """One family's three panels (the COLUMNS against iterations), a line per run."""
    fig = Figure(figsize=(13, 3.6), layout="constrained")
    axes = fig.subplots(1, len(COLUMNS))
    rows = frame[frame["family"] == family]
    for ax, (column, meaning) in zip(axes, COLUMNS.items(), strict=True):
        for name, run in rows.groupby("run", sort=False):
            ax.plot(run["iteration"], run[column], marker="o", markersize=3, label=name)
        ax.set_title(meaning, fontsize=10)
        ax.set_xlabel("pre-training iterations (bin's upper end)")
        ax.xaxis.set_major_formatter(FuncFormatter(kilo))
        if column == "return":
            ax.axhline(0.0, color="0.5", linewidth=0.8)
        else:
            ax.yaxis.set_major_formatter(PercentFormatter(1.0))
            ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{family}: do the skills earn reward? (pre-training episodes, bins of "
                 f"{kilo(width)} iterations)")
    return fig


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures feasibility RUN_DIR... [--out DIR] [--bin N]`."""
    p = argparse.ArgumentParser(prog=f"{PROG} {NAME}", description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR",
                   help="SLIDE or Uniform pre-training run directories (any generator)")
    p.add_argument("--out", type=Path, default=Path("."), help="output folder (default: .)")
    p.add_argument("--bin", type=int, default=BIN, help=f"iterations per bin (default {BIN})")
    args = p.parse_args(argv)
    if args.bin < 1:
        print(f"{NAME}: error: --bin: got {args.bin}, expected a positive number of iterations",
              file=sys.stderr)
        return 2
    try:
        frame = trends([read_run(path) for path in args.run_dirs], args.bin)
    except NotAPretrainingRun as err:
        print(f"{NAME}: error: {err}", file=sys.stderr)
        return 2
    for family in sorted(frame["family"].unique()):
        paths = save(draw(frame, family, args.bin), args.out, f"{NAME}-{family}")
        numbers = args.out / f"{NAME}-{family}.json"
        rows = frame[frame["family"] == family].drop(columns="family")
        numbers.write_text(json.dumps([{k: (None if isinstance(v, float) and math.isnan(v) else v)
                                        for k, v in row.items()}
                                       for row in rows.to_dict("records")], indent=1) + "\n")
        print("wrote " + ", ".join(map(str, [*paths, numbers])))
    return 0
