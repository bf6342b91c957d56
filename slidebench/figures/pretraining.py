"""What a SLIDE (or Uniform) pre-training run learned, from its run directory's files only.

`python -m slidebench.figures pretraining RUN_DIR [RUN_DIR ...] [--out DIR]`

The paper's "Analysis of Generated Tasks and Learned Skills" shows the generator concentrating
each skill on a few object categories and goals in pictures (Fig. 5); this figure puts numbers
on it. Top row, over pre-training iterations (metrics.jsonl, means over bins of 1% of the run):
the generator's mean H(w|z) with its per-skill min..max band against the target H̄ and the
family's maximum, the generator's α, the skills' SAC α, the discriminator's held-out and
training accuracy against chance 1/K, and the episode return in the generated task
(feasibility). Below, the generator at the end (skills.pt, or checkpoint.pt for a run still
going): per categorical parameter a skills x values heatmap of p(value | z), per continuous
parameter each skill's mean ± std against the uniform's. A Uniform run's tasks are Uniform(W)
for every skill, so that part shows the uniform itself.

Output per run: OUT/pretraining-<family>.png and .pdf, and OUT/pretraining-<family>.json with
per skill H(w|z), per categorical parameter max p(value | z), per continuous one the mean and std,
and the answer to "does g concentrate object categories and goal locations per skill?" as the
mean over skills against the uniform's values. OUT defaults to each RUN_DIR itself.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd
import seaborn as sns
import torch
import yaml
from matplotlib.axes import Axes
from matplotlib.figure import Figure, SubFigure
from matplotlib.ticker import FuncFormatter
from scipy import stats
from torch.distributions import Categorical

from slidebench import results
from slidebench.envs.registry import family_of
from slidebench.envs.spec import TaskSpace, task_space
from slidebench.figures import PROG
from slidebench.figures.plotting import kilo, method_label, save
from slidebench.learners.generator import TaskGenerator, TruncatedUnitNormal, max_entropy
from slidebench.learners.partition import Partition
from slidebench.run import load_checkpoint

NAME = "pretraining"
BIN_FRACTION = 0.01                # trends: means over bins of 1% of the logged iterations
TAIL_FRACTION = 0.1
"""The end of a run, for the summary's numbers: its last tenth (our choice: per-episode estimates
such as q's held-out accuracy on one batch swing by half their value between 1% bins)."""
UNIFORM_STD = 1.0 / math.sqrt(12)  # std of Uniform[0, 1]: a continuous parameter's, per unit range
# The parameter groups of the headline question, by name suffix (both families' spellings):
# PushEnv places goals by continuous x/y, TidyEnv by a categorical destination per category.
GROUPS = {"object categories": ("_category",),
          "goal locations": ("_goal_x", "_goal_y", "_destination")}
# A skill counts as concentrated on a parameter (our thresholds, for the summary's counts) when
# one value has p >= 0.9, or its std is at most half the uniform's.
CONCENTRATED_P = 0.9
CONCENTRATED_STD = 0.5
COLUMNS = 6                        # panels per row, the trends' row included
# An episode counts as rewarded when |return| exceeds this (our threshold): 20 um of net progress
# (push.REWARD_SCALE = 5 per metre). Objects left alone are not quite still: without the noslip
# post-solver (session 19) their soft friction rows let them creep up to 0.4 um per episode,
# returns up to 2.7e-6 over 60 PushEnv episodes with the hand held still (tests/test_physics.py
# holds such episodes below a tenth of this threshold); the 1e-6 used before (when they returned 0
# up to round-off) counted 40% of them.
REWARDED = 1e-4


class NotAPretrainingRun(ValueError):
    """RUN_DIR is not a pre-training run with a task generator (the command exits 2)."""


@dataclass(frozen=True)
class PretrainingRun:
    """A run directory's settings and its pre-training metrics (one row per episode)."""

    path: Path
    family: str
    method: str
    generator: str                 # "learned" (SLIDE's g), "uniform" (the Uniform baseline), "partition"
    n_skills: int
    hidden: int
    target_entropy: float
    pretrain_iters: int
    metrics: pd.DataFrame


def read_metrics(path: Path, phase: str = "pretrain") -> pd.DataFrame:
    """The rows of one phase ("pretrain" or "target") of metrics.jsonl. A line that is not JSON
    is dropped: a live run appends to the file, so its last line may be cut off mid-write."""
    rows = []
    for line in results.read_text(path).splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    frame = pd.DataFrame(rows)
    if frame.empty or "phase" not in frame:
        return pd.DataFrame({"iteration": pd.Series(dtype=float)})
    frame = frame[frame["phase"] == phase].reset_index(drop=True)
    frame["rewarded"] = (frame["return"].abs() > REWARDED).astype(float)
    return frame


def read_run(path: Path) -> PretrainingRun:
    """The run at `path`; NotAPretrainingRun naming what is missing when it is not one."""
    metrics, config = results.metrics_file(path), path / "config.yaml"
    if metrics is None:
        raise NotAPretrainingRun(f"{path}: no metrics.jsonl (not a run directory)")
    if not config.is_file():
        raise NotAPretrainingRun(f"{path}: no config.yaml (not a run directory)")
    cfg = yaml.safe_load(config.read_text()) or {}
    method = cfg.get("method") or {}
    name = str(method.get("name", "?"))
    if "generator_learner" not in method:
        raise NotAPretrainingRun(f"{path}: method {name!r} has no task generator (this figure "
                                 "reads SLIDE or Uniform pre-training runs)")
    generator = "uniform" if name == "uniform" else str(method.get("generator", "learned"))
    frame = read_metrics(metrics)
    if frame.empty:
        raise NotAPretrainingRun(f"{path}: metrics.jsonl has no pre-training episodes yet")
    learner = method["generator_learner"]
    return PretrainingRun(path, family_of(str(cfg["task"])), name, generator,
                          int(method["n_skills"]), int(learner["hidden"]),
                          float(learner["target_entropy"]), int(cfg["budget"]["pretrain_iters"]),
                          frame)


def binned(frame: pd.DataFrame, fraction: float = BIN_FRACTION) -> pd.DataFrame:
    """Means of every numeric column over bins of `fraction` of the logged iterations (at least
    one iteration wide); `iteration` becomes each bin's mean iteration. An episode is logged at
    its last iteration, so bin k holds iterations (k w, (k + 1) w]: the run's last episode falls
    in the last full bin instead of a bin of its own. NaNs (a metric not yet logged, e.g. SAC's
    before its warmup) are skipped, so a bin is NaN only where none was."""
    width = max(1, math.ceil(float(frame["iteration"].max()) * fraction))
    numeric = frame.select_dtypes("number")
    bins = ((numeric["iteration"] - 1) // width).clip(lower=0)
    return numeric.groupby(bins).mean().reset_index(drop=True)


# --------------------------------------------------------------------------- the generator


@dataclass(frozen=True)
class SkillDistributions:
    """g(w|z) of K skills, per parameter: p(value | z) [K, n] for a categorical one, the mean and
    std [K] in the parameter's own unit for a continuous one, and H(w|z) [K] (nats, the
    generator's units: slidebench/learners/generator.py)."""

    space: TaskSpace
    probs: dict[str, np.ndarray]
    mean: dict[str, np.ndarray]
    std: dict[str, np.ndarray]
    entropy: np.ndarray

    @property
    def n_skills(self) -> int:
        return len(self.entropy)


def from_generator(generator: TaskGenerator) -> SkillDistributions:
    """The distributions of a generator's skills. A continuous parameter's law is a Gaussian
    truncated to its range, so its mean and std are the truncated law's (scipy), not loc and
    scale."""
    space = generator.space
    z = torch.arange(generator.n_skills)
    with torch.no_grad():
        marginals = generator.distributions(z)
        entropy = generator.entropy(z).numpy()
    probs, mean, std = {}, {}, {}
    for p in space.parameters:
        if p.kind == "categorical":
            probs[p.name] = cast(Categorical, marginals[p.name]).probs.numpy()
            continue
        dist = cast(TruncatedUnitNormal, marginals[p.name])
        loc, scale = dist.loc.double().numpy(), dist.scale.double().numpy()
        law = stats.truncnorm((0.0 - loc) / scale, (1.0 - loc) / scale, loc=loc, scale=scale)
        mean[p.name] = p.low + (p.high - p.low) * law.mean()
        std[p.name] = (p.high - p.low) * law.std()
    return SkillDistributions(space, probs, mean, std, entropy)


def uniform(space: TaskSpace, n_skills: int = 1) -> SkillDistributions:
    """Uniform(W) for each of `n_skills` skills: the Uniform baseline's tasks, and the reference
    every skill is compared with."""
    ones = np.ones(n_skills)
    return SkillDistributions(
        space,
        {p.name: np.full((n_skills, len(p.choices)), 1.0 / len(p.choices))
         for p in space.parameters if p.kind == "categorical"},
        {p.name: ones * (p.low + p.high) / 2 for p in space.parameters if p.kind == "continuous"},
        {p.name: ones * (p.high - p.low) * UNIFORM_STD
         for p in space.parameters if p.kind == "continuous"},
        ones * max_entropy(space))


def from_partition(space: TaskSpace, partition: Partition) -> SkillDistributions:
    """The distributions of a hard partition's skills: one-hot on each categorical parameter,
    uniform over each continuous one's interval (its entropy is ln(bins) below the uniform's)."""
    modes = partition.modes
    probs = {p.name: np.array([[float(m.values[p.name] == c) for c in p.choices] for m in modes])
             for p in space.parameters if p.kind == "categorical"}
    continuous = [p.name for p in space.parameters if p.kind == "continuous"]
    mean = {name: np.array([sum(m.intervals[name]) / 2 for m in modes]) for name in continuous}
    std = {name: np.array([(m.intervals[name][1] - m.intervals[name][0]) * UNIFORM_STD
                           for m in modes]) for name in continuous}
    entropy = (max_entropy(space) - sum(math.log(len(p.choices)) for p in space.parameters
                                        if p.kind == "categorical")
               - len(continuous) * math.log(partition.bins))
    return SkillDistributions(space, probs, mean, std, np.full(len(modes), entropy))


def load_generator(run: PretrainingRun) -> tuple[SkillDistributions, str]:
    """The skills' task distributions at the end of the run's pre-training, and where they came
    from (for the title): skills.pt, else checkpoint.pt (a run still going) at its iteration."""
    space = task_space(run.family)
    if run.generator == "uniform":
        return uniform(space, run.n_skills), "tasks drawn from Uniform(W) for every skill"
    skills, checkpoint = run.path / "skills.pt", run.path / "checkpoint.pt"
    if skills.is_file():
        pieces = torch.load(skills, map_location="cpu", weights_only=False)
        source = f"from skills.pt (end of pre-training, iteration {run.pretrain_iters})"
    elif checkpoint.is_file():
        saved = load_checkpoint(checkpoint).loop
        pieces, loop = saved["method"], saved["counters"]
        iteration = loop["iteration"] if loop["phase"] == "pretrain" else run.pretrain_iters
        source = (f"from checkpoint.pt (iteration {iteration} of {run.pretrain_iters}, "
                  "pre-training still going)" if loop["phase"] == "pretrain" else
                  f"from checkpoint.pt (end of pre-training, iteration {iteration})")
    else:
        raise NotAPretrainingRun(f"{run.path}: neither skills.pt nor checkpoint.pt (no "
                                 "generator saved yet)")
    if run.generator == "partition":
        partition = Partition(space, 0, 1, 0)
        partition.load_state_dict(pieces["partition"])
        return from_partition(space, partition), "a fixed mode of W per skill " + source
    generator = TaskGenerator(space, run.n_skills, run.hidden)
    generator.load_state_dict(pieces["generator"]["generator"])
    return from_generator(generator), "g " + source


# --------------------------------------------------------------------------- the summary


def group_of(name: str) -> str | None:
    """The headline group a parameter belongs to (GROUPS), or None."""
    return next((g for g, suffixes in GROUPS.items() if name.endswith(suffixes)), None)


def concentration(dists: SkillDistributions, names: Sequence[str]) -> dict[str, float]:
    """How concentrated the skills are on the parameters `names`, against the uniform: over
    skills and parameters, the mean of max p(value | z) for the categorical ones (uniform: the
    mean 1/n) and the share of (skill, parameter) pairs with max p >= CONCENTRATED_P; the mean
    of std / range for the continuous ones (uniform: 1/sqrt(12) = 0.289) and the share with a
    std of at most CONCENTRATED_STD times the uniform's."""
    space, out = dists.space, {}
    categorical = [n for n in names if space[n].kind == "categorical"]
    continuous = [n for n in names if space[n].kind == "continuous"]
    if categorical:
        max_p = np.stack([dists.probs[n].max(1) for n in categorical])
        out["mean_max_p"] = float(max_p.mean())
        out["uniform_max_p"] = float(np.mean([1 / len(space[n].choices) for n in categorical]))
        out[f"share_max_p_at_least_{CONCENTRATED_P:g}"] = float((max_p >= CONCENTRATED_P).mean())
    if continuous:
        fraction = np.stack([dists.std[n] / (space[n].high - space[n].low) for n in continuous])
        out["mean_std_fraction"] = float(fraction.mean())
        out["uniform_std_fraction"] = UNIFORM_STD
        out[f"share_std_at_most_{CONCENTRATED_STD:g}_uniform"] = float(
            (fraction <= CONCENTRATED_STD * UNIFORM_STD).mean())
    return out


def episode_lengths(metrics: pd.DataFrame, fraction: float = TAIL_FRACTION) -> dict[str, float]:
    """Mean episode length in steps over the first and the last `fraction` of the logged
    episodes. Each row is logged at an episode's end, so the step between consecutive rows'
    iterations is that episode's length; under the horizon means episodes ended early (a table
    collision terminates one)."""
    lengths = metrics["iteration"].diff().fillna(metrics["iteration"].iloc[0]).to_numpy()
    return first_and_last(lengths, fraction)


def first_and_last(values: np.ndarray, fraction: float) -> dict[str, float]:
    """Means of `values` (one per episode, in order) over the first and the last `fraction`."""
    k = max(1, int(len(values) * fraction))
    return {"first": float(values[:k].mean()), "last": float(values[-k:].mean())}


def sac_health(metrics: pd.DataFrame, prefix: str = "skill/",
               loss_key: str = "critic_loss") -> dict[str, float]:
    """A learner over the run (prefix "skill/": the skills' SAC, "sac/": the flat baseline's;
    "dqn/" with loss_key "loss": pi_h, whose TD loss takes the critic loss's place and which has
    no α), on the trends' bins: the range of α, the critic loss's median bin, and its peak with
    where it was (a critic that diverges shows here long before in the returns)."""
    trend = binned(metrics)
    column = f"{prefix}{loss_key}"
    if column not in trend or trend[column].isna().all():
        return {}
    loss = trend[column]
    alpha = trend.get(f"{prefix}alpha", pd.Series([float("nan")]))
    peak = int(loss.idxmax())
    return {"alpha_min": float(alpha.min()), "alpha_max": float(alpha.max()),
            "critic_loss_median": float(loss.median()),
            "critic_loss_max": float(loss.max()),
            "critic_loss_max_at": float(trend["iteration"].iloc[peak]),
            "critic_loss_last": float(loss.dropna().iloc[-1])}


def summary(run: PretrainingRun, dists: SkillDistributions, source: str) -> dict[str, Any]:
    """The figure's numbers: the run, the trends' means over its last TAIL_FRACTION, per skill
    and per parameter the generator at the end, and the headline concentration per GROUPS entry."""
    space, ref = dists.space, uniform(dists.space)
    tail = binned(run.metrics, TAIL_FRACTION).iloc[-1]
    skills = []
    for z in range(dists.n_skills):
        skill: dict[str, Any] = {"z": z, "entropy": float(dists.entropy[z])}
        skill["max_p"] = {n: float(p[z].max()) for n, p in dists.probs.items()}
        skill["argmax"] = {n: space[n].choices[int(p[z].argmax())] for n, p in dists.probs.items()}
        skill["mean"] = {n: float(m[z]) for n, m in dists.mean.items()}
        skill["std"] = {n: float(s[z]) for n, s in dists.std.items()}
        skills.append(skill)
    parameters: dict[str, dict[str, Any]] = {}
    for p in space.parameters:
        if p.kind == "categorical":
            parameters[p.name] = {"kind": p.kind, "mean_max_p": float(dists.probs[p.name].max(1).mean()),
                                  "uniform_max_p": float(ref.probs[p.name].max())}
        else:
            parameters[p.name] = {"kind": p.kind, "unit": p.unit,
                                  "mean_std": float(dists.std[p.name].mean()),
                                  "uniform_std": float(ref.std[p.name][0]),
                                  "uniform_mean": float(ref.mean[p.name][0])}
    groups = {g: [p.name for p in space.parameters if group_of(p.name) == g] for g in GROUPS}
    return {
        "episode_length": episode_lengths(run.metrics),
        "rewarded_share": first_and_last(run.metrics["rewarded"].to_numpy(), TAIL_FRACTION),
        "skill_sac": sac_health(run.metrics),
        "run_dir": str(run.path), "family": run.family, "method": run.method,
        "generator": run.generator, "source": source, "n_skills": run.n_skills,
        "target_entropy": run.target_entropy, "max_entropy": max_entropy(space),
        "tail": {k: float(tail[k]) for k in tail.index if np.isfinite(tail[k])},
        "entropy": {"mean": float(dists.entropy.mean()), "min": float(dists.entropy.min()),
                    "max": float(dists.entropy.max())},
        "concentration": {g: {"parameters": names, **concentration(dists, names)}
                          for g, names in groups.items() if names},
        "parameters": parameters,
        "skills": skills,
    }


# --------------------------------------------------------------------------- drawing


def label_axes(ax: Axes, title: str, ylabel: str) -> None:
    """A trend panel's title, labels, iterations in thousands and a light grid."""
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("pre-training iterations")
    ax.set_ylabel(ylabel)
    ax.xaxis.set_major_formatter(FuncFormatter(kilo))
    ax.grid(alpha=0.3)


def plot_lines(ax: Axes, trend: pd.DataFrame, columns: dict[str, str]) -> bool:
    """Draw each logged `columns` entry (metric -> legend label) against iterations; False when
    none was logged (the panel then says so)."""
    drawn = False
    for colour, (column, label) in zip(sns.color_palette("deep"), columns.items(), strict=False):
        if column in trend and trend[column].notna().any():
            ax.plot(trend["iteration"], trend[column], color=colour, linewidth=1.3, label=label)
            drawn = True
    if not drawn:
        ax.text(0.5, 0.5, "not logged by this run", ha="center", va="center",
                transform=ax.transAxes, color="0.4")
        ax.set_xlim(0, float(trend["iteration"].max()))   # the run's span, as the other panels
    return drawn


def draw_trends(axes: Sequence[Axes], run: PretrainingRun, space: TaskSpace) -> None:
    """The top row: generator entropy, generator α, SAC α, discriminator accuracy, return and
    the share of rewarded episodes."""
    trend = binned(run.metrics)
    ax = axes[0]
    if plot_lines(ax, trend, {"generator/entropy": "mean over skills"}):
        ax.fill_between(trend["iteration"], trend["generator/entropy_min"],
                        trend["generator/entropy_max"], alpha=0.25, label="skills' min..max")
    ax.axhline(run.target_entropy, color="black", linestyle="--", linewidth=1,
               label=rf"target $\bar{{H}}$ = {run.target_entropy:g}")
    ax.axhline(max_entropy(space), color="0.4", linestyle=":", linewidth=1,
               label=f"family max {max_entropy(space):.2f}")
    ax.legend(fontsize=7)
    label_axes(ax, "generator H(w|z)", "nats")

    plot_lines(axes[1], trend, {"generator/alpha": "α"})
    label_axes(axes[1], "generator α", "α")

    if plot_lines(axes[2], trend, {"skill/alpha": "α"}):
        axes[2].set_yscale("log")
    label_axes(axes[2], "skills' SAC α", "α (log scale)")

    ax = axes[3]
    plot_lines(ax, trend, {"discriminator/heldout_accuracy": "held-out",
                           "discriminator/accuracy": "training batch"})
    ax.axhline(1 / run.n_skills, color="black", linestyle="--", linewidth=1,
               label=f"chance 1/K = {1 / run.n_skills:.3g}")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=7)
    label_axes(ax, "discriminator accuracy q(z|τ)", "accuracy")

    plot_lines(axes[4], trend, {"return": "return"})
    label_axes(axes[4], "return in the generated task (feasibility)", "episode return")

    plot_lines(axes[5], trend, {"rewarded": "return ≠ 0"})
    axes[5].set_ylim(0, 1)
    label_axes(axes[5], "episodes that earned any reward", "share of episodes")


def draw_categorical(ax: Axes, dists: SkillDistributions, name: str, colorbar: bool) -> None:
    """Heatmap of p(value | z): one row per skill, sorted by its most likely value and then by
    that value's probability, so skills that share a value form a block."""
    probs, choices = dists.probs[name], dists.space[name].choices
    order = sorted(range(len(probs)), key=lambda z: (int(probs[z].argmax()), -float(probs[z].max())))
    sns.heatmap(probs[order], ax=ax, vmin=0, vmax=1, cmap="rocket_r", cbar=colorbar,
                cbar_kws={"label": "p(value | z)"} if colorbar else None,
                xticklabels=list(choices), yticklabels=False)
    ax.tick_params(axis="x", labelrotation=45, labelsize=7)
    ax.set_ylabel("skills, sorted by argmax" if not colorbar else "")
    ax.set_title(f"{name}\nmean max p {probs.max(1).mean():.2f} (uniform {1 / len(choices):.2f})",
                 fontsize=9)


def draw_continuous(ax: Axes, dists: SkillDistributions, name: str) -> None:
    """Each skill's mean ± std, skills sorted by the mean, over the uniform's mean ± std (grey)."""
    p = dists.space[name]
    mean, std = dists.mean[name], dists.std[name]
    order = np.argsort(mean, kind="stable")
    centre, spread = (p.low + p.high) / 2, (p.high - p.low) * UNIFORM_STD
    ax.axhspan(centre - spread, centre + spread, color="0.85", zorder=0, label="uniform ± std")
    ax.axhline(centre, color="0.5", linewidth=0.8, zorder=0)
    ax.errorbar(np.arange(len(mean)), mean[order], yerr=std[order], fmt="o", markersize=2,
                linewidth=0.7, elinewidth=0.7, color=sns.color_palette("deep")[0])
    ax.set_ylim(p.low, p.high)
    ax.set_xticks([])
    ax.set_xlabel("skills, sorted by mean")
    ax.set_ylabel(p.unit)
    ax.set_title(f"{name}\nmean std {std.mean():.3g} (uniform {spread:.3g})", fontsize=9)
    ax.grid(alpha=0.3, axis="y")


def panel_row(sub: SubFigure, n: int, ncols: int = COLUMNS) -> list[Axes]:
    """`n` panels in rows of `ncols` in a subfigure, the unused ones of the last row hidden."""
    rows = max(1, math.ceil(n / ncols))
    axes = list(sub.subplots(rows, ncols, squeeze=False).flat)
    for ax in axes[n:]:
        ax.set_visible(False)
    return axes[:n]


def draw(run: PretrainingRun, dists: SkillDistributions, source: str) -> Figure:
    """The whole figure: trends on top, then the categorical heatmaps, then the continuous
    strips."""
    space = dists.space
    categorical = [p.name for p in space.parameters if p.kind == "categorical"]
    continuous = [p.name for p in space.parameters if p.kind == "continuous"]
    strip_rows = math.ceil(len(continuous) / COLUMNS)
    heights = [3.2, 3.6 if categorical else 0.01, 2.6 * strip_rows if continuous else 0.01]
    fig = Figure(figsize=(3.6 * COLUMNS, sum(heights) + 0.8), layout="constrained")
    top, middle, bottom = fig.subfigures(3, 1, squeeze=False, height_ratios=heights)[:, 0]
    draw_trends(panel_row(top, 6), run, space)
    for i, (ax, name) in enumerate(zip(panel_row(middle, len(categorical)), categorical,
                                       strict=True)):
        draw_categorical(ax, dists, name, colorbar=i == len(categorical) - 1)
    for ax, name in zip(panel_row(bottom, len(continuous)), continuous, strict=True):
        draw_continuous(ax, dists, name)
    fig.suptitle(f"{method_label(run.method)} pre-training on {run.family}, K = {run.n_skills}: "
                 f"{run.path}\nbelow the trends: {source}", fontsize=11)
    return fig


def build(run: PretrainingRun, out: Path) -> list[Path]:
    """Figure and summary of one run into `out`; returns the paths written."""
    dists, source = load_generator(run)
    name = f"{NAME}-{run.family}"
    paths = save(draw(run, dists, source), out, name)
    path = out / f"{name}.json"
    path.write_text(json.dumps(summary(run, dists, source), indent=1) + "\n")
    return [*paths, path]


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures pretraining RUN_DIR [RUN_DIR ...] [--out DIR]`."""
    p = argparse.ArgumentParser(prog=f"{PROG} {NAME}", description=__doc__.splitlines()[0])
    p.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR",
                   help="SLIDE or Uniform pre-training run directories (one figure each)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: each RUN_DIR itself)")
    args = p.parse_args(argv)
    try:
        runs = [read_run(path) for path in args.run_dirs]
        families = [run.family for run in runs]
        if args.out is not None and len(set(families)) < len(families):
            raise NotAPretrainingRun(f"--out {args.out}: two runs of one family would write the "
                                     "same pretraining-<family> files; draw them one at a time")
        for run in runs:
            paths = build(run, args.out or run.path)
            print("wrote " + ", ".join(map(str, paths)))
    except NotAPretrainingRun as err:
        print(f"{NAME}: error: {err}", file=sys.stderr)
        return 2
    return 0
