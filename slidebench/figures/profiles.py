"""Beyond the paper: performance profiles and aggregate intervals (rliable's figures).

Left: the performance profile of oracle-normalised final return over all six targets, the
fraction of runs scoring above tau for each method with a 95% stratified bootstrap band. Right:
IQM and mean of the same scores per method with their 95% CIs. Reads the `comparison` sweep.
Output: paper/profile.png and paper/profile.pdf.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from slidebench.figures import data, stats, summary
from slidebench.figures.data import COMPARISON
from slidebench.figures.plotting import method_label, palette, parse, save

NAME = "profile"


def draw(final: pd.DataFrame, out: str | Path, *, reps: int = 2000, seed: int = stats.SEED) -> list[Path]:
    """The profile figure from per-run normalised final returns (summary.final_scores); the paths.
    `reps` resamples bound the profile's bands (rliable uses 2k for profiles); the IQM and mean
    panel uses the report's `stats.REPS`, so its numbers are REPORT.md's."""
    comp = final[final["sweep"] == COMPARISON]
    methods = [m for m in data.METHODS if m in set(comp["method"])]
    methods += [m for m in dict.fromkeys(comp["method"]) if m not in methods]
    scores = stats.score_matrices(comp, by="method", keys=methods)
    profile = stats.performance_profile(scores, stats.profile_taus(scores), reps=reps, seed=seed)
    agg = stats.aggregates(scores, seed=seed)   # the report's resample count, so the numbers agree
    colours = palette()
    fig = Figure(figsize=(11, 3.8), layout="constrained")
    left, right = fig.subplots(1, 2, width_ratios=[1.4, 1])
    for method in methods:
        p = profile[profile["key"] == method]
        colour = colours.get(method, "grey")
        left.plot(p["tau"], p["fraction"], color=colour, label=method_label(method), linewidth=1.6)
        left.fill_between(p["tau"], p["low"], p["high"], color=colour, alpha=0.2, linewidth=0)
    left.axvline(1.0, **{"color": "black", "linestyle": "--", "linewidth": 1.0}, label="oracle")
    left.set_xlabel(r"oracle-normalised final return $\tau$")
    left.set_ylabel(r"fraction of runs with score $> \tau$")
    left.set_title("Performance profile (all targets)")
    left.set_ylim(-0.02, 1.02)
    left.grid(alpha=0.3)
    left.legend(fontsize=7, frameon=False)
    offsets = {"IQM": -0.15, "mean": 0.15}
    markers = {"IQM": "o", "mean": "s"}
    ys = np.arange(len(methods))[::-1]
    for metric, dy in offsets.items():
        a = agg[agg["metric"] == metric].set_index("key").reindex(methods)
        err = np.vstack([a["point"] - a["low"], a["high"] - a["point"]])
        for y, method, (_, r), lo, hi in zip(ys, methods, a.iterrows(), err[0], err[1], strict=True):
            right.errorbar(r.point, y + dy, xerr=[[lo], [hi]], fmt=markers[metric], capsize=3,
                           color=colours.get(method, "grey"), markersize=5,
                           label=metric if method == methods[0] else None)
    right.set_yticks(ys, [method_label(m) for m in methods])
    right.axvline(1.0, color="black", linestyle="--", linewidth=1.0)
    right.set_xlabel("oracle-normalised final return")
    right.set_title("IQM (circles) and mean (squares), 95% CIs")
    right.grid(alpha=0.3, axis="x")
    return save(fig, out, NAME)


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures profile [--results R] [--out O] [--allow-missing]`."""
    args = parse(NAME, __doc__.splitlines()[0], argv)
    frame = data.load_results(args.results)
    final, _missing = summary.final_scores(frame, data.require_oracle(args.results),
                                           data.expected_grid(COMPARISON, args.sweeps),
                                           allow_missing=args.allow_missing, root=args.results)
    paths = draw(final, args.out)
    print("wrote " + ", ".join(map(str, paths)))
    return 0
