"""Fig. 7 of the paper: the ablations on PushEnv-A, final return per variant.

Three panels: the objective's terms (full, without inter-skill diversity, without intra-skill
diversity, without feasibility), the number of skills K (1, 4, 16, 64, 256) and the target
intra-skill entropy H̄ (1..5). Each bar is the mean over seeds of the run's final return (mean of
its last `stats.LAST_K` evaluations), the error bar ±1 standard deviation over seeds, the dots the
seeds; the dashed line is the scripted oracle on PushEnv-A. Reads the sweeps `ablation_terms`,
`ablation_skills`, `ablation_entropy`; an ablation without results is left out (one line says
which and how to make them), so one ablation's results draw its panel. Output: paper/fig7.png
and paper/fig7.pdf.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from slidebench.figures import data, stats
from slidebench.figures.data import ABLATION_SWEEPS, ABLATION_TASK
from slidebench.figures.plotting import ORACLE_STYLE, palette, parse, save

NAME = "fig7"
PANELS = {
    "ablation_terms": ("Objective terms", "objective"),
    "ablation_skills": ("Number of skills", "K"),
    "ablation_entropy": ("Target intra-skill entropy", r"$\bar{\mathcal{H}}$"),
}
TERM_LABELS = {"full": "full", "no_inter_skill_diversity": "− inter-skill\ndiversity",
               "no_intra_skill_diversity": "− intra-skill\ndiversity", "no_feasibility": "− feasibility"}


def variant_label(variant: str) -> str:
    """Tick label of a variant: 'K64' -> '64', 'H3' -> '3', terms spelled out."""
    if variant in TERM_LABELS:
        return TERM_LABELS[variant]
    if variant[:1] in "KH" and variant[1:].isdigit():
        return variant[1:]
    return variant


def expected_grid(sweeps_dir: str | Path | None = None) -> pd.DataFrame:
    """The three ablation sweeps' expected runs in one grid."""
    return pd.concat([data.expected_grid(s, sweeps_dir) for s in ABLATION_SWEEPS], ignore_index=True)


def skipped_line(absent: Sequence[str], root: str | Path | None = None) -> str:
    """The one line naming the panels left out for lack of results, and how to make them."""
    titles = ", ".join(PANELS[s][0] for s in absent)
    return (f"{NAME}: skipped {len(absent)} of {len(PANELS)} panels ({titles}): "
            f"{data.no_results(absent, root)}")


def draw(frame: pd.DataFrame, oracle: pd.DataFrame | None, out: str | Path, *,
         expected: pd.DataFrame | None = None, allow_missing: bool = False,
         root: str | Path | None = None, last_k: int = stats.LAST_K,
         panels: Sequence[str] | None = None) -> list[Path]:
    """Fig. 7 from the long results frame; returns the paths. `panels`: the ablation sweeps drawn,
    by default those with results (NoResultsError when none has). Missing runs of a drawn panel:
    as in fig6.draw."""
    panels = data.sweeps_with_results(frame, list(PANELS), root) if panels is None else list(panels)
    expected = expected_grid() if expected is None else expected
    expected = expected[expected["sweep"].isin(panels)]
    rows, missing = data.complete_runs(frame[frame["sweep"].isin(panels)], expected,
                                       allow_missing=allow_missing, root=root)
    data.check_oracle_for("Fig. 7", oracle, allow_missing)
    final = stats.final_returns(rows, last_k)
    colour = palette()["slide"]
    fig = Figure(figsize=(4.5 * len(panels), 3.6), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, sweep in zip(axes, panels, strict=True):
        title, xlabel = PANELS[sweep]
        variants = list(dict.fromkeys(expected.loc[expected["sweep"] == sweep, "variant"]))
        sub = final[final["sweep"] == sweep]
        if not sub.empty:
            sns.barplot(data=sub, x="variant", y="final_return", order=variants, errorbar="sd",
                        color=colour, alpha=0.75, capsize=0.2, err_kws={"linewidth": 1.2}, ax=ax)
            # one fixed offset per seed instead of seaborn's random jitter: redraws are identical
            run_seeds = sorted(sub["seed"].unique())
            sns.stripplot(data=sub, x="variant", y="final_return", order=variants, hue="seed",
                          hue_order=run_seeds, palette=["black"] * len(run_seeds), dodge=True,
                          jitter=False, size=3, legend=False, ax=ax)
        else:
            ax.text(0.5, 0.5, "no complete runs", ha="center", va="center", transform=ax.transAxes,
                    color="firebrick", backgroundcolor="white")
            ax.set_xlim(-0.5, len(variants) - 0.5)
        lacking = data.missing_summary(m for m in missing if m.sweep == sweep)
        for i, variant in enumerate(variants):
            seeds = lacking.get(("slide", ABLATION_TASK, variant))
            if seeds:
                ax.annotate(f"missing\nseed {','.join(map(str, seeds))}", (i, 0),
                            xycoords=("data", "axes fraction"), xytext=(0, 4), textcoords="offset points",
                            ha="center", va="bottom", fontsize=6.5, color="firebrick")
        if oracle is not None and ABLATION_TASK in oracle.index:
            reference = float(oracle.loc[ABLATION_TASK, "oracle_return"])
            ax.axhline(reference, label="oracle (scripted)", **ORACLE_STYLE)
            if sub.empty:
                ax.set_ylim(min(0.0, reference), max(0.0, reference) * 1.1)
        ax.set_xticks(np.arange(len(variants)), [variant_label(v) for v in variants])
        ax.set_title(f"{title} ({ABLATION_TASK})")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("final average return")
        ax.grid(alpha=0.3, axis="y")
    if oracle is not None:
        fig.legend(handles=axes[0].get_legend_handles_labels()[0][:1], loc="outside lower right",
                   fontsize=7, frameon=False)
    return save(fig, out, NAME)


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures fig7 [--results R] [--out O] [--allow-missing]`."""
    args = parse(NAME, __doc__.splitlines()[0], argv)
    frame = data.load_results(args.results)
    panels = data.sweeps_with_results(frame, list(PANELS), args.results)
    absent = [s for s in PANELS if s not in panels]
    if absent:
        print(skipped_line(absent, args.results), file=sys.stderr)
    paths = draw(frame, data.read_oracle(args.results), args.out, expected=expected_grid(args.sweeps),
                 allow_missing=args.allow_missing, root=args.results, panels=panels)
    print("wrote " + ", ".join(map(str, paths)))
    return 0
