"""Learning curves of any results directory: one panel per task, one line per method and variant.

The paper's figures (fig6, fig7) read the paper's grids; this one reads whatever a user's own
sweep or runs left: every run under RESULTS_DIR with evaluations, grouped by (method, variant), the
mean over seeds of `average_return` with a ±1 standard deviation shade over seeds (as Fig. 6), the
seeds counted in the legend, and the scripted oracle as a dashed line where RESULTS_DIR (or the
checkout's results/) has its table. Output: OUT/curves.png and .pdf, OUT defaulting to RESULTS_DIR
itself, so the committed paper/ is written only when asked for.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd
import seaborn as sns
from matplotlib.lines import Line2D

from slidebench.figures import PROG, data
from slidebench.figures.plotting import (
    ORACLE_STYLE,
    label_return_axes,
    method_label,
    save,
    task_panels,
)
from slidebench.sweep.spec import DEFAULT_VARIANT

NAME = "curves"


def label(method: str, variant: str) -> str:
    """A line's name: the method, and its variant when the sweep had variants."""
    plain = variant in ("", DEFAULT_VARIANT)
    return method_label(method) if plain else f"{method_label(method)} {variant}"


def draw(frame: pd.DataFrame, oracle: pd.DataFrame | None, out: str | Path) -> list[Path]:
    """The figure from the long results frame (one row per evaluation); returns the paths."""
    if frame.empty:
        raise FileNotFoundError("no evaluations under this results directory (eval.csv rows)")
    several = frame["sweep"].nunique() > 1        # a root holding several sweeps names each
    frame = frame.assign(line=[(f"{s}: " if several else "") + label(m, str(v)) for s, m, v in
                               zip(frame["sweep"], frame["method"], frame["variant"], strict=True)])
    seeds = frame.groupby("line")["seed"].nunique()
    frame["line"] = frame["line"].map(lambda name: f"{name} ({seeds[name]} seed"
                                      f"{'s' if seeds[name] > 1 else ''})")
    tasks = list(dict.fromkeys(sorted(frame["task"])))
    fig, axes = task_panels(len(tasks), legend_height=0.8)
    lines = sorted(frame["line"].unique())
    colours = dict(zip(lines, sns.color_palette("tab10", len(lines)), strict=True))
    for ax, task in zip(axes, tasks, strict=True):
        sub = frame[frame["task"] == task]
        sns.lineplot(data=sub, x="iteration", y="average_return", hue="line",
                     hue_order=[n for n in lines if n in set(sub["line"])], palette=colours,
                     errorbar="sd", ax=ax, legend=False, linewidth=1.4)
        if oracle is not None and task in oracle.index:
            ax.axhline(float(oracle.loc[task, "oracle_return"]), **ORACLE_STYLE)
        label_return_axes(ax, task)
    handles = [Line2D([], [], color=colours[n], linewidth=2, label=n) for n in lines]
    if oracle is not None and any(t in oracle.index for t in tasks):
        handles.append(Line2D([], [], label="oracle (scripted)", **ORACLE_STYLE))
    columns = max(1, min(len(handles), min(3, len(axes)) - 1))    # one fewer than the panels
    fig.legend(handles=handles, loc="outside lower center", ncol=columns, frameon=False)
    return save(fig, out, NAME)


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures curves RESULTS_DIR [--out DIR]`."""
    p = argparse.ArgumentParser(prog=f"{PROG} {NAME}",
                                description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="a results directory (a sweep's results_dir, or any "
                                              "folder of run directories)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: RESULTS_DIR itself)")
    args = p.parse_args(argv)
    if not args.results.is_dir():
        p.error(f"RESULTS_DIR: {args.results} is not a directory")
    oracle = data.read_oracle(args.results)
    if oracle is None:
        oracle = data.read_oracle(Path(__file__).resolve().parents[2] / "results")
    frame = data.load_results(args.results)
    if frame.empty:         # one sweep's folder (<root>/<sweep>) rather than a results root
        frame = data.load_results(args.results.parent)
        frame = frame[frame["sweep"] == args.results.name]
    paths = draw(frame, oracle, args.out or args.results)
    print("wrote " + ", ".join(map(str, paths)))
    return 0
