"""Fig. 6 of the paper: average return vs. iterations on each target task, six methods.

One panel per target (PushEnv-A/B/C, TidyEnv-A/B/C), one curve per method: the mean over seeds of
the evaluation `average_return`, with a ±1 standard deviation shade over seeds (the paper's
"curves indicate the average return and the shades indicate the standard deviations"), and the
scripted oracle's mean return as a dashed reference line. Reads the `comparison` sweep.
Output: paper/fig6.png and paper/fig6.pdf.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import seaborn as sns
from matplotlib.lines import Line2D

from slidebench.figures import data
from slidebench.figures.data import COMPARISON, MissingRun
from slidebench.figures.plotting import (
    ORACLE_STYLE,
    label_return_axes,
    method_label,
    palette,
    parse,
    save,
    task_panels,
)

NAME = "fig6"


def missing_note(missing: Sequence[MissingRun], task: str, expected: pd.DataFrame) -> str:
    """The panel's note naming the seeds each method lacks on `task`, one method a line ('' when
    none; 'all seeds' when a method has none there)."""
    lines = []
    for (m, t, v), seeds in data.missing_summary(missing).items():
        if t != task:
            continue
        wanted = expected[(expected["method"] == m) & (expected["task"] == t) & (expected["variant"] == v)]
        shown = "all seeds" if len(seeds) >= len(wanted) else f"seed {', '.join(map(str, seeds))}"
        lines.append(f"missing {method_label(m)}: {shown}")
    return "\n".join(lines)


def draw(frame: pd.DataFrame, oracle: pd.DataFrame | None, out: str | Path, *,
         expected: pd.DataFrame | None = None, allow_missing: bool = False,
         root: str | Path | None = None) -> list[Path]:
    """Fig. 6 from the long results frame (and the oracle table, indexed by task); returns the paths.

    Raises MissingRunsError naming every expected run that is absent or unfinished, unless
    `allow_missing`, in which case each panel notes what it lacks."""
    expected = data.expected_grid(COMPARISON) if expected is None else expected
    rows, missing = data.complete_runs(frame[frame["sweep"] == COMPARISON], expected,
                                       allow_missing=allow_missing, root=root)
    data.check_oracle_for("Fig. 6", oracle, allow_missing)
    tasks = list(dict.fromkeys(expected["task"]))
    methods = list(dict.fromkeys(expected["method"]))
    colours = palette()
    fig, axes = task_panels(len(tasks), legend_height=0.6)
    last = float(rows["iteration"].max()) if not rows.empty else 1.0
    for ax, task in zip(axes, tasks, strict=True):
        sub = rows[rows["task"] == task]
        if sub.empty:
            ax.text(0.5, 0.5, "no complete runs", ha="center", va="center", transform=ax.transAxes,
                    color="firebrick", backgroundcolor="white")
            ax.set_xlim(0, last)
        else:
            present = [m for m in methods if m in set(sub["method"])]
            sns.lineplot(data=sub, x="iteration", y="average_return", hue="method", hue_order=present,
                         palette={m: colours.get(m, "grey") for m in present}, errorbar="sd",
                         ax=ax, legend=False, linewidth=1.4)
        if oracle is not None and task in oracle.index:
            ax.axhline(float(oracle.loc[task, "oracle_return"]), **ORACLE_STYLE)
        note = missing_note(missing, task, expected)
        if note and not sub.empty:
            ax.text(0.02, 0.98, note, ha="left", va="top", fontsize=6.5, color="firebrick",
                    transform=ax.transAxes, bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
        label_return_axes(ax, task)
    handles = [Line2D([], [], color=colours.get(m, "grey"), linewidth=2, label=method_label(m))
               for m in methods]
    if oracle is not None:
        handles.append(Line2D([], [], label="oracle (scripted)", **ORACLE_STYLE))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False)
    return save(fig, out, NAME)


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures fig6 [--results R] [--out O] [--allow-missing]`."""
    args = parse(NAME, __doc__.splitlines()[0], argv)
    frame = data.load_results(args.results)
    paths = draw(frame, data.read_oracle(args.results), args.out,
                 expected=data.expected_grid(COMPARISON, args.sweeps),
                 allow_missing=args.allow_missing, root=args.results)
    print("wrote " + ", ".join(map(str, paths)))
    return 0
