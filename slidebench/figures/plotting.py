"""Shared plotting pieces: the command-line options every figure takes, one palette, PNG+PDF output.

A figure command reading any results root but the default results/ writes beside those results
unless `--out` says otherwise, so trying the figures on other results never overwrites the
committed paper/.

Figures are built on `matplotlib.figure.Figure` objects (never pyplot's global state), so drawing
works headless and in tests without choosing a backend.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import seaborn as sns
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from slidebench.figures import PROG
from slidebench.figures.data import DEFAULT_RESULTS, METHOD_LABELS, METHODS, is_default_results

PAPER = Path("paper")             # the committed figures (nox -s figures)
FORMATS = ("png", "pdf")
DPI = 200
ORACLE_STYLE: dict[str, Any] = {"color": "black", "linestyle": "--", "linewidth": 1.2}


def palette() -> dict[str, tuple[float, float, float]]:
    """One colour per method, the same in every figure (SLIDE first, in seaborn's deep palette)."""
    colours = sns.color_palette("deep", len(METHODS))
    return dict(zip(METHODS, colours, strict=True))


def method_label(method: str) -> str:
    """The name a method carries in legends and tables."""
    return METHOD_LABELS.get(method, method)


def kilo(value: float, _pos: int = 0) -> str:
    """Axis ticks in thousands of iterations: 20000 -> '20k'."""
    return f"{value / 1000:g}k" if value else "0"


def task_panels(n_tasks: int, legend_height: float) -> tuple[Figure, list[Axes]]:
    """A figure of one return-vs-iterations panel per task, three to a row (the unused ones of
    the last row hidden), with `legend_height` inches below for a figure legend."""
    ncols = min(3, n_tasks)
    nrows = math.ceil(n_tasks / ncols)
    fig = Figure(figsize=(4.2 * ncols, 3.3 * nrows + legend_height), layout="constrained")
    axes = list(fig.subplots(nrows, ncols, squeeze=False).flat)
    for ax in axes[n_tasks:]:
        ax.set_visible(False)
    return fig, axes[:n_tasks]


def label_return_axes(ax: Axes, title: str) -> None:
    """Title, axis labels, iterations in thousands and a light grid: every curve panel's look."""
    ax.set_title(title)
    ax.set_xlabel("iterations")
    ax.set_ylabel("average return")
    ax.xaxis.set_major_formatter(FuncFormatter(kilo))
    ax.grid(alpha=0.3)


def save(fig: Figure, out: str | Path, name: str, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Write `fig` as out/name.<fmt> for each format; return the paths. The files carry no
    creation date, so the same results give byte-identical figures (a redraw shows no diff)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out / f"{name}.{fmt}"
        # constrained layout: no tight-bbox pass
        fig.savefig(path, dpi=DPI, metadata={"CreationDate": None} if fmt == "pdf" else None)
        paths.append(path)
    return paths


def parser(command: str, description: str) -> argparse.ArgumentParser:
    """The options every figure command shares, under the usage `python -m slidebench.figures
    COMMAND`."""
    p = argparse.ArgumentParser(prog=f"{PROG} {command}", description=description)
    p.add_argument("--results", type=Path, default=DEFAULT_RESULTS,
                   help="results root: one scale's folder (default: results/mini, where the "
                        "scale=mini sweeps write; results/paper for the paper's budget; "
                        "results/mini-legacy, the committed runs of an older code version)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: paper/ for the default results/mini, otherwise "
                        "the results root itself)")
    p.add_argument("--sweeps", type=Path, default=Path("sweeps"),
                   help="sweep files that define the expected runs (default: sweeps/)")
    p.add_argument("--allow-missing", action="store_true",
                   help="draw missing or unfinished runs as missing (with a warning) instead of failing")
    return p


def parse(command: str, description: str, argv: list[str] | None,
          extend: Callable[[argparse.ArgumentParser], object] | None = None) -> argparse.Namespace:
    """`argv` parsed by `parser` (plus a command's own options, `extend`), with `--out` filled
    in: paper/ only for the default results/mini."""
    p = parser(command, description)
    if extend is not None:
        extend(p)
    args = p.parse_args(argv)
    if args.out is None:
        args.out = PAPER if is_default_results(args.results) else args.results
    return args
