"""paper/REPORT.md: the paper's six qualitative claims, checked against our results.

`python -m slidebench.figures report [--results R] [--out O] [--allow-missing]`.

This module writes the report: the verdicts and the evidence tables of every claim, the compute
and scale used, whether anything learned, how our setup differs from the paper, and the rules in
words. What each claim's verdict is, and the thresholds and rules that decide it, are claims.py's
(pure functions over the per-run final scores); nothing here decides a verdict.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from slidebench.figures import data, stats, summary
from slidebench.figures.claims import (
    BASELINES,
    COMPETITIVE_GAP,
    EQUIVALENCE_MARGIN,
    LEARNED,
    MIN_EFFECT,
    RULES,
    SINGLE_MODE,
    TERMS_INTRA,
    BeatsAll,
    Claim,
    Evidence,
    Optimum,
    SacGaps,
    TermCosts,
    VersusHRL,
    assess,
    competitiveness,
)
from slidebench.figures.data import ABLATION_TASK, COMPARISON
from slidebench.figures.plotting import method_label, parse
from slidebench.figures.stats import Interval

PAPER_BUDGET = {"pretrain_iters": 500_000, "target_iters": 800_000, "eval_every": 10_000,
                "eval_episodes": 50}
PAPER_PARAMETERS = {"PushEnv": 15, "TidyEnv": 12}


# ---------------------------------------------------------------------------------------------
# Evidence tables


def _fmt(iv: Interval, digits: int = 2) -> str:
    if not np.isfinite(iv.point):
        return "—"
    if not np.isfinite(iv.low):
        return f"{iv.point:+.{digits}f} [no CI]"
    return f"{iv.point:+.{digits}f} [{iv.low:+.{digits}f}, {iv.high:+.{digits}f}]"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def evidence_markdown(evidence: Evidence | None) -> str:
    """A claim's evidence as markdown: a sentence saying what the numbers are, then their table
    ('' when the claim has none)."""
    match evidence:
        case BeatsAll(tasks, diffs):
            rows = [[t, *[_fmt(diffs[t, b]) if (t, b) in diffs else "—" for b in BASELINES]] for t in tasks]
            return ("SLIDE − baseline, oracle-normalised final return, mean difference [95% CI]:\n\n"
                    + _table(["target", *[method_label(b) for b in BASELINES]], rows))
        case SacGaps(gaps):
            rows = [[t, "single-mode" if t in SINGLE_MODE else "multi-mode", _fmt(iv), competitiveness(iv)]
                    for t, iv in gaps.items()]
            return (f"Gap SLIDE − SAC [95% CI]; competitive = CI below {COMPETITIVE_GAP:g}:\n\n"
                    + _table(["target", "kind", "gap", "SAC is"], rows))
        case VersusHRL(n_tasks, diffs):
            rows = [[k, _fmt(iv)] for k, iv in diffs.items()]
            return (f"X − HRL over all {n_tasks} targets [95% CI]; the claim holds if below "
                    f"{EQUIVALENCE_MARGIN:g}:\n\n" + _table(["method", "X − HRL"], rows))
        case TermCosts(ablated, costs, excess):
            rows = [[v, _fmt(costs[v]), _fmt(excess[v]) if v in excess else "—"] for v in ablated]
            return (f"Normalised final return on {ABLATION_TASK}; cost = full − variant, excess = variant − "
                    f"{TERMS_INTRA} [95% CI]:\n\n" + _table(["variant", "cost", "excess"], rows))
        case Optimum(paper, grid, means, vs_paper):
            rows = [[v, f"{means[v]:.3f}" if np.isfinite(means[v]) else "—",
                     _fmt(vs_paper[v]) if v in vs_paper else ("(paper)" if v == paper else "—")]
                    for v in grid]
            return (f"Normalised final return on {ABLATION_TASK} per variant; {paper} − variant "
                    "[95% CI]:\n\n" + _table(["variant", "mean", f"{paper} − variant"], rows))
    return ""


# ---------------------------------------------------------------------------------------------
# Compute, scale, differences


def scale_budgets() -> dict[str, dict[str, Any]]:
    """The named scales' budgets (slidebench/conf/scale/*.yaml), to name the scale a run used."""
    folder = Path(__file__).resolve().parents[1] / "conf" / "scale"
    out = {}
    for path in sorted(folder.glob("*.yaml")):
        out[path.stem] = (yaml.safe_load(path.read_text()) or {}).get("budget", {})
    return out


def scale_name(budget: Mapping[str, Any], scales: Mapping[str, Mapping[str, Any]]) -> str:
    """The scale whose budget matches `budget` on every key it names, else 'custom'."""
    for name, ref in scales.items():
        if ref and all(budget.get(k) == v for k, v in ref.items()):
            return name
    return "custom"


def compute_section(compute: pd.DataFrame, scales: Mapping[str, Mapping[str, Any]]) -> str:
    """Markdown: per sweep and budget, the runs, the compute in CPU-hours and the scale."""
    if compute.empty:
        return "No run directories with a status.json were found under the results root."
    rows = []
    for r in compute.itertuples(index=False):
        budget = yaml.safe_load(r.budget) or {}
        shown = ", ".join(f"{k}={budget[k]}" for k in ("pretrain_iters", "target_iters", "eval_every",
                                                        "eval_episodes") if k in budget)
        rows.append([r.sweep, "pre-training" if r.kind == "pretrain" else "target runs",
                     scale_name(budget, scales), shown or "—", f"{r.complete}/{r.runs}",
                     f"{r.seconds / 3600:.2f}"])
    total = compute["seconds"].sum() / 3600
    return (_table(["sweep", "jobs", "scale", "budget", "complete", "job-hours"], rows)
            + f"\n\nTotal: {total:.2f} job-hours: the sum of each job's wall-clock `seconds` in its "
            "status.json (a job runs on one CPU thread, so this is close to CPU-hours). A shared "
            "pre-training is its own job, counted once however many target runs start from it.")


def learning_section(final: pd.DataFrame, threshold: float = LEARNED) -> str:
    """Markdown: per sweep and method, how many runs reach `threshold` of the oracle's return and
    the best normalised final return, so a reader sees whether the scale run let anything learn
    (when nothing did, every verdict is inconclusive by construction, not by a tie)."""
    if final.empty:
        return "No complete runs."
    def order(key: tuple[Any, Any]) -> tuple[int, int, str]:
        sweep, method = key
        return (data.SWEEPS.index(sweep) if sweep in data.SWEEPS else len(data.SWEEPS),
                data.METHODS.index(method) if method in data.METHODS else len(data.METHODS), str(method))

    rows = []
    for (sweep, method), group in sorted(final.groupby(["sweep", "method"]), key=lambda g: order(g[0])):
        scores = group["normalised_return"].to_numpy(dtype=float)
        rows.append([sweep, method_label(str(method)), f"{int((scores >= threshold).sum())}/{len(scores)}",
                     f"{np.max(scores):.3f}", f"{np.mean(scores):.3f}"])
    learned = int((final["normalised_return"].to_numpy(dtype=float) >= threshold).sum())
    head = (f"A run counts as having learned when its final return reaches {threshold:g} of the "
            f"oracle's. {learned} of {len(final)} complete runs do.")
    if learned == 0:
        head += (" Nothing has learned at this scale, so no claim can be tested here: every verdict "
                 "is inconclusive because every method sits at the same floor, not because the "
                 "methods tie at a useful level (each claim's why says what its rule alone would say).")
    return head + "\n\n" + _table(["sweep", "method", "runs learned", "best normalised", "mean normalised"],
                                   rows)


def _num(value: Any) -> str:
    return f"{value:,}" if isinstance(value, int) else str(value)


def differences(budgets: Sequence[Mapping[str, Any]], seeds: int | None = None) -> list[str]:
    """Every way our setup differs from the paper's, as markdown bullets (`seeds`: the most seeds
    any compared configuration has in our results)."""
    from slidebench.envs.spec import task_space

    ours = {f: len(task_space(f).names) for f in PAPER_PARAMETERS}
    try:
        mujoco = metadata.version("mujoco")
    except metadata.PackageNotFoundError:  # pragma: no cover
        mujoco = "?"
    items = [
        f"**Simulator**: MuJoCo {mujoco} through dm_control composer; the paper used PyBullet "
        "(\"a real-time physics engine\", Coumans 2019). Contact, friction and control dynamics differ.",
        "**Robot model**: a 7-DoF Sawyer built from its published kinematics with primitive geoms; "
        "the paper's Sawyer used geometry and physical parameters matching the real "
        "robot. Action interface (end-effector position targets, plus a gripper value in TidyEnv) as "
        "in the paper.",
        "**Task parameter design**: the paper names the variables but not their ranges, the target "
        "tasks' parameters, the reward scale or the control timing (no appendix or code is public). "
        f"Ours: PushEnv {ours['PushEnv']} variables (paper {PAPER_PARAMETERS['PushEnv']}), TidyEnv "
        f"{ours['TidyEnv']} (paper {PAPER_PARAMETERS['TidyEnv']}); ranges, targets A/B/C (A multi-mode, "
        "B single-mode, C in between: each target's `meaning` in tasks/*.yaml), rewards and timing are "
        "our design (tasks/README.md). Absolute returns are therefore not comparable with the paper's "
        "axes; the claims are about orderings, which are.",
        "**Oracle reference**: our figures draw a scripted oracle that reads the true task parameters "
        "(results/oracle.csv); the paper has no such line. It is also the normaliser of every statistic.",
        "**Iterations** are environment steps (our reading of the paper's \"iterations\").",
        "**Hyperparameters**: the paper chose each method's by random search; ours are in "
        "slidebench/conf/method/*.yaml with their sources, not searched.",
    ]
    seen = [dict(b) for b in budgets if b]
    paper = ", ".join(f"{k}={v:,}" for k, v in PAPER_BUDGET.items())
    if seen:
        shown = sorted({", ".join(f"{k}={_num(b.get(k, '?'))}" for k in PAPER_BUDGET) for b in seen})
        seeds_text = f" with {seeds} seeds" if seeds else ""
        items.append(f"**Scale**: the paper ran {paper} with 5 seeds. Ours: " + "; ".join(shown)
                     + f"{seeds_text}. Curves and verdicts are at that scale only.")
    else:
        items.append(f"**Scale**: the paper ran {paper} with 5 seeds; our scale is unknown (no config.yaml "
                     "found).")
    items.append("**Statistics**: beyond the paper's mean ± std curves, we report final-return IQM and "
                 "mean with stratified bootstrap CIs, probabilities of improvement and a performance "
                 "profile (rliable's protocol), and decide every claim by a written rule.")
    return items


# ---------------------------------------------------------------------------------------------
# Rendering


def render(claims: Sequence[Claim], *, tables: dict[str, pd.DataFrame] | None, compute: str,
           differences_md: Sequence[str], missing: Sequence[str] = (), learning: str = "",
           oracle: pd.DataFrame | None = None, figures: Sequence[str] = (),
           source: str = "results/mini", spotcheck: str = "") -> str:
    """The whole REPORT.md as a string (pure: everything it shows arrives as an argument)."""
    out = ["# Reproduction report: SLIDE (Fang et al., RSS 2021)", "",
           f"Generated by `python -m slidebench.figures report` from `{source}/` (figures and numbers are "
           "recomputed from the run directories; edit the generator, not this file).", "",
           "## Verdicts", "",
           _table(["#", "claim", "verdict"],
                  [[str(c.number), c.statement, f"**{c.verdict}**"] for c in claims]),
           ""]
    if missing:
        out += ["**Missing runs** (left out of every number below, `--allow-missing`):", ""]
        out += [f"- `{line}`" for line in missing] + [""]
    out += ["## Scale and compute used", "", compute, ""]
    if learning:
        out += ["## Did anything learn at this scale?", "", learning, ""]
    if spotcheck:
        out += ["## Paper-budget spot check", "", spotcheck, ""]
    if figures:
        out += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    out += ["## Claims", ""]
    for c in claims:
        out += [f"### {c.number}. {c.statement}", "", f"**Verdict: {c.verdict}** — {c.why}.", ""]
        evidence = evidence_markdown(c.evidence)
        if evidence:
            out += [evidence, ""]
    if tables is not None:
        out += ["## Aggregate statistics (beyond the paper)", "",
                "Oracle-normalised final return over all targets (comparison sweep), 95% stratified "
                "bootstrap CIs:", "", summary.markdown(tables), ""]
        per = tables["per_task"]
        if not per.empty:
            methods = [m for m in data.METHODS if m in set(per["method"])]
            rows = []
            for t in dict.fromkeys(per["task"]):
                sub = per[per["task"] == t].set_index("method")
                has_ref = oracle is not None and t in oracle.index
                ref = f"{oracle.loc[t, 'oracle_return']:.2f}" if has_ref else "—"  # type: ignore[union-attr]
                rows.append([t, *[_mean_std(sub.loc[m]) if m in sub.index else "—" for m in methods], ref])
            out += ["Raw final return (mean ± std over seeds):", "",
                    _table(["target", *[method_label(m) for m in methods], "oracle"], rows), ""]
    out += ["## How our setup differs from the paper", ""] + [f"- {d}" for d in differences_md] + [""]
    out += ["## Decision rules and statistics", "",
            f"- Final return of a run: mean of its last {stats.LAST_K} evaluations; normalised by the "
            "scripted oracle's mean return on the same target.",
            f"- CIs: 95% percentile stratified bootstrap ({stats.REPS:,} resamples, seed {stats.SEED}; "
            "scipy.stats.bootstrap, one sample per task and method).",
            f"- Thresholds: competitive gap {COMPETITIVE_GAP:g}, equivalence margin {EQUIVALENCE_MARGIN:g}, "
            f"smallest effect {MIN_EFFECT:g}, learned {LEARNED:g} (fractions of the oracle's return).", ""]
    out += ["The rules, verbatim from the generator:", "", "```", *RULES.splitlines(), "```"]
    return "\n".join(out).rstrip() + "\n"


def _mean_std(row: pd.Series) -> str:
    std = 0.0 if pd.isna(row["std"]) else float(row["std"])
    return f"{row['mean']:.2f} ± {std:.2f} (n={row['n']})"


# ---------------------------------------------------------------------------------------------


def build(frame: pd.DataFrame, oracle: pd.DataFrame, root: str | Path, *,
          sweeps_dir: str | Path | None = "sweeps", allow_missing: bool = False,
          figures: Sequence[str] = ("fig6.png", "fig7.png", "profile.png"), spotcheck: str = "",
          **kw: Any) -> str:
    """The REPORT.md text from the results frame, the oracle table and the run directories."""
    expected = pd.concat([data.expected_grid(s, sweeps_dir) for s in data.SWEEPS], ignore_index=True)
    final, missing = summary.final_scores(frame, oracle, expected, allow_missing=allow_missing, root=root)
    claims = assess(final, **kw)
    tables = summary.comparison_tables(final, **kw) if (final["sweep"] == COMPARISON).any() else None
    compute = data.compute_used(root)
    budgets = [yaml.safe_load(b) for b in compute["budget"]] if not compute.empty else []
    seeds = int(final.groupby(["sweep", "method", "task", "variant"])["seed"].nunique().max()) \
        if not final.empty else None
    return render(claims, tables=tables, compute=compute_section(compute, scale_budgets()),
                  differences_md=differences(budgets, seeds), learning=learning_section(final),
                  missing=data.missing_lines(missing, expected), oracle=oracle, figures=figures,
                  source=Path(root).as_posix().rstrip("/"), spotcheck=spotcheck)


def main(argv: list[str] | None = None) -> int:
    """`python -m slidebench.figures report`: write paper/REPORT.md."""
    from slidebench.figures import budget, spotcheck  # only here: `spotcheck` is also an argument above

    def options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--spotcheck", type=Path, default=spotcheck.FOLDER,
                       help="the paper-budget spot check's sweep folder, reported in its own "
                            f"section when it holds runs (default: {spotcheck.FOLDER}/)")
        p.add_argument("--probes", type=Path, default=spotcheck.PROBES,
                       help="pre-training probes, reported after the spot check's runs "
                            f"(default: {spotcheck.PROBES}/)")
        p.add_argument("--superseded", type=Path, default=spotcheck.SUPERSEDED,
                       help="where spot checks of earlier code lie (<folder>/spotcheck*), listed "
                            f"after the current one (default: {spotcheck.SUPERSEDED}/)")

    args = parse("report", __doc__.splitlines()[0], argv, options)
    frame = data.load_results(args.results)
    oracle = data.require_oracle(args.results)
    returns = spotcheck.oracle_returns(oracle)
    text = build(frame, oracle, args.results, sweeps_dir=args.sweeps,
                 allow_missing=args.allow_missing,
                 spotcheck=spotcheck.section(args.spotcheck, returns, [
                     p.relative_to(args.out).as_posix() for ext in ("png", "gif")
                     for p in sorted((args.out / "spotcheck").glob(f"*.{ext}"))],
                     spotcheck.superseded_folders(args.superseded), args.probes,
                     budget.report_lines(args.spotcheck, returns, sweeps_dir=args.sweeps)))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "REPORT.md"
    path.write_text(text)
    print(f"wrote {path}")
    return 0

