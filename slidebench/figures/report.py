"""paper/REPORT.md: the paper's six qualitative claims, checked against our results.

`python -m slidebench.figures report [--results R] [--out O] [--allow-missing]`.

Every claim gets a plain verdict, "reproduced", "not reproduced" or "inconclusive", from an
explicit rule over 95% stratified bootstrap CIs of oracle-normalised final returns (stats.py). A
difference "D = A - B" below is the difference of task-averaged means with its CI; "D > 0" means the
whole CI lies above 0 and D is at least MIN_EFFECT (0.05 of the oracle's return), "D < 0" the
mirror image: a difference must be both significant and large enough to matter. Before any rule, a
claim whose sweep has no run reaching LEARNED (0.1) of the oracle's return is inconclusive: its
methods are compared at the floor, where nothing has learned (the report still shows what the rule
alone would say). A claim that would be reproduced with some of its targets or variants lacking
results is inconclusive too. The rules (pure functions, tested):

1. SLIDE beats every baseline on every target. D = SLIDE - baseline per (target, baseline).
   Reproduced if D > 0 for every pair; not reproduced if D < 0 for any pair; else inconclusive.
2. SAC is competitive only on the single-mode targets (PushEnv-B, TidyEnv-B). Gap G = SLIDE - SAC
   per target; SAC is "competitive" on a target if G's CI lies below COMPETITIVE_GAP (0.25 of the
   oracle return), "not competitive" if it lies above it. Reproduced if SAC is competitive on every
   single-mode target and not competitive on every other; not reproduced if any target is
   classified the other way; else inconclusive.
3. DIAYN and DADS are no better than HRL. D = X - HRL over all targets, for X in DIAYN, DADS.
   Reproduced if every D's CI lies below EQUIVALENCE_MARGIN (0.1): neither is better by a
   meaningful margin; not reproduced if any D's CI lies above the margin; else inconclusive.
4. Removing any objective term costs return on PushEnv-A, intra-skill diversity most. Cost
   C_v = full - v for each ablated variant v; excess E_v = v - no_intra for the two other ablations.
   Reproduced if every C_v > 0 and every E_v > 0; not reproduced if any C_v < 0 or any E_v < 0;
   else inconclusive.
5. The best number of skills is near 64; 6. the best H̄ is near 3. With p the paper's value, N its
   neighbours on our grid and the grid's two ends: D_v = p - v. Not reproduced if some v outside
   {p} ∪ N has D_v < 0 (a value far from the paper's is significantly better); reproduced if the
   variant with the highest mean is in {p} ∪ N and D_v > 0 for both ends (an interior optimum at or
   beside p); else inconclusive.

With 5 seeds a percentile bootstrap CI is narrow-ish (it ignores the uncertainty of the spread
itself), so "reproduced" here means "consistent with the claim at this scale and seed count", not
a proof; and at a scale far below the paper's a "not reproduced" may only mean "not yet learned".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping, Sequence
from enum import StrEnum
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from slidebench.figures import data, stats, summary
from slidebench.figures.data import ABLATION_TASK, ABLATIONS, COMPARISON, TARGETS
from slidebench.figures.plotting import method_label, parse
from slidebench.figures.stats import Interval

COMPETITIVE_GAP = 0.25
EQUIVALENCE_MARGIN = 0.1
MIN_EFFECT = 0.05
"""The smallest difference (a fraction of the oracle's return) that counts as one: our choice,
half the equivalence margin; below it a CI that excludes 0 is precision, not an effect (with runs
stuck at 0, float residues of 1e-17 give CIs that exclude 0)."""
LEARNED = 0.1
"""A run has learned something when its final return reaches this fraction of the oracle's."""
SINGLE_MODE = ("PushEnv-B", "TidyEnv-B")
BASELINES = ("sac", "hrl", "diayn", "dads", "uniform")
TERMS_FULL = "full"
TERMS_INTRA = "no_intra_skill_diversity"
PAPER_BUDGET = {"pretrain_iters": 500_000, "target_iters": 800_000, "eval_every": 10_000,
                "eval_episodes": 50}
PAPER_PARAMETERS = {"PushEnv": 15, "TidyEnv": 12}


class Verdict(StrEnum):
    """The three plain outcomes of a claim."""

    REPRODUCED = "reproduced"
    NOT_REPRODUCED = "not reproduced"
    INCONCLUSIVE = "inconclusive"


@dataclasses.dataclass(frozen=True)
class Claim:
    """One of the paper's claims with its verdict, why, and the measured numbers (markdown)."""

    number: int
    statement: str
    verdict: Verdict
    why: str
    evidence: str = ""


# ---------------------------------------------------------------------------------------------
# Decision rules: pure functions of intervals


def _names(keys: Collection[Any]) -> str:
    return ", ".join(" vs ".join(k) if isinstance(k, tuple) else str(k) for k in keys)


def better(iv: Interval, min_effect: float = MIN_EFFECT) -> bool:
    """"D > 0": the CI lies above 0 and the difference is at least `min_effect`."""
    return iv.above(0) and iv.point >= min_effect


def worse(iv: Interval, min_effect: float = MIN_EFFECT) -> bool:
    """"D < 0": the CI lies below 0 and the difference is at most -`min_effect`."""
    return iv.below(0) and iv.point <= -min_effect


def verdict_beats_all(diffs: Mapping[Any, Interval]) -> tuple[Verdict, str]:
    """Claim 1: `diffs[(target, baseline)]` = SLIDE - baseline."""
    if not diffs:
        return Verdict.INCONCLUSIVE, "no comparisons available"
    lost = [k for k, iv in diffs.items() if worse(iv)]
    won = [k for k, iv in diffs.items() if better(iv)]
    if lost:
        return Verdict.NOT_REPRODUCED, f"a baseline is significantly better in: {_names(lost)}"
    if len(won) == len(diffs):
        return Verdict.REPRODUCED, f"SLIDE is significantly better in all {len(diffs)} pairs"
    unclear = [k for k in diffs if k not in won]
    return Verdict.INCONCLUSIVE, (f"SLIDE is significantly better in {len(won)} of {len(diffs)} pairs; "
                                  f"the CI includes 0, or the gap is below {MIN_EFFECT:g}, in: "
                                  f"{_names(unclear)}")


def verdict_sac_single_mode(gaps: Mapping[str, Interval], single_mode: Collection[str] = SINGLE_MODE,
                            gap: float = COMPETITIVE_GAP) -> tuple[Verdict, str]:
    """Claim 2: `gaps[target]` = SLIDE - SAC (normalised); competitive = the gap's CI below `gap`."""
    if not gaps or not any(t in single_mode for t in gaps) or all(t in single_mode for t in gaps):
        return Verdict.INCONCLUSIVE, "needs single-mode and multi-mode targets"
    competitive = {t for t, iv in gaps.items() if iv.below(gap)}
    distant = {t for t, iv in gaps.items() if iv.above(gap)}
    wrong = sorted({t for t in single_mode if t in distant}
                   | {t for t in competitive if t not in single_mode})
    if wrong:
        shown = [f"{t} ({'competitive' if t in competitive else 'not competitive'})" for t in wrong]
        return Verdict.NOT_REPRODUCED, "classified against the claim: " + ", ".join(shown)
    right = {t for t in gaps if (t in competitive if t in single_mode else t in distant)}
    if len(right) == len(gaps):
        return Verdict.REPRODUCED, (f"SAC within {gap:g} of SLIDE on {', '.join(sorted(competitive))} and "
                                    f"further behind on every other target")
    return Verdict.INCONCLUSIVE, ("the gap's CI straddles the competitive threshold on: "
                                  + ", ".join(sorted(t for t in gaps if t not in right)))


def verdict_no_better(diffs: Mapping[str, Interval],
                      margin: float = EQUIVALENCE_MARGIN) -> tuple[Verdict, str]:
    """Claim 3: `diffs[method]` = method - HRL (normalised, over all targets)."""
    if not diffs:
        return Verdict.INCONCLUSIVE, "no comparisons available"
    better = [k for k, iv in diffs.items() if iv.above(margin)]
    if better:
        return Verdict.NOT_REPRODUCED, f"better than HRL by more than {margin:g}: {_names(better)}"
    if all(iv.below(margin) for iv in diffs.values()):
        return Verdict.REPRODUCED, f"each is within {margin:g} of HRL or below it"
    unclear = [k for k, iv in diffs.items() if not iv.below(margin)]
    return Verdict.INCONCLUSIVE, f"the CI reaches above the {margin:g} margin for: {_names(unclear)}"


def verdict_terms(costs: Mapping[str, Interval], excess: Mapping[str, Interval]) -> tuple[Verdict, str]:
    """Claim 4: `costs[v]` = full - v per ablated variant; `excess[v]` = v - no_intra for the others."""
    if not costs:
        return Verdict.INCONCLUSIVE, "no ablations available"
    helps = [k for k, iv in costs.items() if worse(iv)]
    bigger = [k for k, iv in excess.items() if worse(iv)]
    if helps or bigger:
        parts = []
        if helps:
            parts.append(f"removing it significantly raises return: {_names(helps)}")
        if bigger:
            parts.append(f"costs significantly more than removing intra-skill diversity: {_names(bigger)}")
        return Verdict.NOT_REPRODUCED, "; ".join(parts)
    if all(better(iv) for iv in costs.values()) and excess and all(better(iv) for iv in excess.values()):
        return Verdict.REPRODUCED, "every removal costs return, removing intra-skill diversity the most"
    unclear = [k for k, iv in costs.items() if not better(iv)] + \
              [f"intra vs {k}" for k, iv in excess.items() if not better(iv)]
    return Verdict.INCONCLUSIVE, (f"the CI includes 0, or the difference is below {MIN_EFFECT:g}, "
                                  f"for: {_names(unclear)}")


def verdict_optimum(means: Mapping[str, float], vs_paper: Mapping[str, Interval], paper: str,
                    near: Collection[str], edges: Collection[str]) -> tuple[Verdict, str]:
    """Claims 5, 6: `means[v]` per variant; `vs_paper[v]` = paper - v for every other v."""
    finite = {k: v for k, v in means.items() if np.isfinite(v)}
    if paper not in finite or len(finite) < 2:
        return Verdict.INCONCLUSIVE, "too few variants with results"
    close = {paper, *near}
    far_better = [v for v, iv in vs_paper.items() if v not in close and worse(iv)]
    if far_better:
        return Verdict.NOT_REPRODUCED, f"significantly better than {paper}: {_names(far_better)}"
    top = max(finite.values())
    tied = [k for k, v in finite.items() if top - v <= stats.TIE_TOLERANCE]
    best = (f"best mean at {tied[0]}" if len(tied) == 1 else
            f"best mean tied ({top:.2f}) between {_names(tied)}")
    ends_worse = [e for e in edges if e in vs_paper and better(vs_paper[e])]
    if set(tied) <= close and len(ends_worse) == len(edges):
        return Verdict.REPRODUCED, f"{best}; {paper} significantly beats both ends ({_names(edges)})"
    parts = [best]
    if len(ends_worse) < len(edges):
        unclear = [e for e in edges if e not in ends_worse]
        parts.append(f"{paper} is not significantly better (by {MIN_EFFECT:g} or more) than "
                     f"{_names(unclear)}")
    return Verdict.INCONCLUSIVE, "; ".join(parts)


# ---------------------------------------------------------------------------------------------
# Evidence: intervals from the per-run final scores


def _matrix(final: pd.DataFrame, sweep: str, by: str, key: str, tasks: Sequence[str]) -> np.ndarray:
    sub = final[(final["sweep"] == sweep) & (final[by] == key)]
    return stats.score_matrices(sub, by=by, keys=[key], tasks=tasks)[key] if not sub.empty else \
        np.full((0, len(tasks)), np.nan)


def _has(matrix: np.ndarray) -> bool:
    return bool(np.isfinite(matrix).any())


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


def _inconclusive(number: int, statement: str, why: str) -> Claim:
    return Claim(number, statement, Verdict.INCONCLUSIVE, why)


def _unless_lacking(verdict: Verdict, why: str, lacking: bool, what: str) -> tuple[Verdict, str]:
    """A "reproduced" that rests on only part of the claim's targets or variants is inconclusive."""
    if lacking and verdict == Verdict.REPRODUCED:
        return Verdict.INCONCLUSIVE, f"{why}, but {what}"
    return verdict, why


def gate_on_learning(claim: Claim, final: pd.DataFrame, sweep: str,
                     threshold: float = LEARNED) -> Claim:
    """The claim, inconclusive when no run of `sweep` reaches `threshold` of the oracle's return:
    an ordering of methods that all sit at the floor says nothing about the paper's claim, whatever
    the rule makes of it (the why keeps what the rule alone said)."""
    scores = final.loc[final["sweep"] == sweep, "normalised_return"].to_numpy(dtype=float)
    if scores.size == 0 or claim.verdict == Verdict.INCONCLUSIVE or (scores >= threshold).any():
        return claim
    return dataclasses.replace(claim, verdict=Verdict.INCONCLUSIVE, why=(
        f"no run of the {sweep} sweep reaches {threshold:g} of the oracle's return, so this compares "
        f"methods where nothing has learned (the rule alone would say {claim.verdict}: {claim.why})"))


def claim_comparison(final: pd.DataFrame, **kw: Any) -> list[Claim]:
    """Claims 1-3 from the comparison sweep's per-run normalised final returns."""
    s1 = "SLIDE beats every baseline on every target."
    s2 = "SAC is competitive only on the single-mode targets (PushEnv-B, TidyEnv-B)."
    s3 = "DIAYN and DADS are no better than HRL."
    tasks = [t for t in TARGETS if t in set(final.loc[final["sweep"] == COMPARISON, "task"])]
    if not tasks:
        why = "the comparison sweep has no complete runs"
        return [_inconclusive(1, s1, why), _inconclusive(2, s2, why), _inconclusive(3, s3, why)]
    per_task = {(m, t): _matrix(final, COMPARISON, "method", m, [t]) for m in data.METHODS for t in tasks}
    diffs = {(t, b): stats.difference_interval(per_task["slide", t], per_task[b, t], **kw)
             for t in tasks for b in BASELINES if _has(per_task["slide", t]) and _has(per_task[b, t])}
    v1, why1 = _unless_lacking(*verdict_beats_all(diffs), len(diffs) < len(TARGETS) * len(BASELINES),
                               "some (target, method) pairs have no results")
    rows1 = [[t, *[_fmt(diffs[t, b]) if (t, b) in diffs else "—" for b in BASELINES]] for t in tasks]
    ev1 = ("SLIDE − baseline, oracle-normalised final return, mean difference [95% CI]:\n\n"
           + _table(["target", *[method_label(b) for b in BASELINES]], rows1))
    claims = [Claim(1, s1, v1, why1, ev1)]

    gaps = {t: diffs[t, "sac"] for t in tasks if (t, "sac") in diffs}
    v2, why2 = _unless_lacking(*verdict_sac_single_mode(gaps), len(gaps) < len(TARGETS),
                               "some targets have no SLIDE or SAC results")
    rows2 = [[t, "single-mode" if t in SINGLE_MODE else "multi-mode", _fmt(iv),
              "competitive" if iv.below(COMPETITIVE_GAP) else
              "not competitive" if iv.above(COMPETITIVE_GAP) else "unclear"] for t, iv in gaps.items()]
    ev2 = (f"Gap SLIDE − SAC [95% CI]; competitive = CI below {COMPETITIVE_GAP:g}:\n\n"
           + _table(["target", "kind", "gap", "SAC is"], rows2))
    claims.append(Claim(2, s2, v2, why2, ev2))

    hrl = _matrix(final, COMPARISON, "method", "hrl", tasks)
    diffs3 = {}
    for m in ("diayn", "dads"):
        x = _matrix(final, COMPARISON, "method", m, tasks)
        if _has(x) and _has(hrl) and np.isfinite(x).any(axis=0).all() and np.isfinite(hrl).any(axis=0).all():
            diffs3[method_label(m)] = stats.difference_interval(x, hrl, **kw)
    v3, why3 = _unless_lacking(*verdict_no_better(diffs3), len(tasks) < len(TARGETS),
                               "some targets have no results") if len(diffs3) == 2 else \
        (Verdict.INCONCLUSIVE, "DIAYN, DADS or HRL lack results on some target")
    rows3 = [[k, _fmt(iv)] for k, iv in diffs3.items()]
    ev3 = (f"X − HRL over all {len(tasks)} targets [95% CI]; the claim holds if below "
           f"{EQUIVALENCE_MARGIN:g}:\n\n"
           + _table(["method", "X − HRL"], rows3))
    claims.append(Claim(3, s3, v3, why3, ev3))
    return claims


def claim_terms(final: pd.DataFrame, **kw: Any) -> Claim:
    """Claim 4 from the ablation_terms sweep."""
    statement = ("Removing any objective term costs return on PushEnv-A, and removing intra-skill "
                 "diversity costs most.")
    sweep = "ablation_terms"
    mats = {v: _matrix(final, sweep, "variant", v, [ABLATION_TASK]) for v in ABLATIONS[sweep]}
    if not _has(mats[TERMS_FULL]) or not any(_has(m) for v, m in mats.items() if v != TERMS_FULL):
        return _inconclusive(4, statement, "the ablation_terms sweep has too few complete runs")
    ablated = [v for v in ABLATIONS[sweep] if v != TERMS_FULL and _has(mats[v])]
    costs = {v: stats.difference_interval(mats[TERMS_FULL], mats[v], **kw) for v in ablated}
    excess = ({v: stats.difference_interval(mats[v], mats[TERMS_INTRA], **kw)
               for v in ablated if v != TERMS_INTRA} if TERMS_INTRA in ablated else {})
    verdict, why = _unless_lacking(*verdict_terms(costs, excess),
                                   len(ablated) < len(ABLATIONS[sweep]) - 1,
                                   "some variants have no results")
    rows = [[v, _fmt(costs[v]), _fmt(excess[v]) if v in excess else "—"] for v in ablated]
    evidence = ("Normalised final return on PushEnv-A; cost = full − variant, excess = variant − "
                "no_intra_skill_diversity [95% CI]:\n\n" + _table(["variant", "cost", "excess"], rows))
    return Claim(4, statement, verdict, why, evidence)


def claim_optimum(final: pd.DataFrame, number: int, sweep: str, paper: str, what: str, **kw: Any) -> Claim:
    """Claims 5 and 6 from an ablation sweep over an ordered grid of variants."""
    statement = f"The best {what} is near {paper[1:]}."
    grid = list(ABLATIONS[sweep])
    mats = {v: _matrix(final, sweep, "variant", v, [ABLATION_TASK]) for v in grid}
    means = {v: stats.mean_score(m) if _has(m) else float("nan") for v, m in mats.items()}
    if not _has(mats[paper]):
        return _inconclusive(number, statement, f"the {sweep} sweep has no complete {paper} runs")
    i = grid.index(paper)
    near = [grid[j] for j in (i - 1, i + 1) if 0 <= j < len(grid)]
    edges = [grid[0], grid[-1]]
    vs_paper = {v: stats.difference_interval(mats[paper], m, **kw) for v, m in mats.items()
                if v != paper and _has(m)}
    verdict, why = _unless_lacking(*verdict_optimum(means, vs_paper, paper, near, edges),
                                   len(vs_paper) < len(grid) - 1, "some variants have no results")
    rows = [[v, f"{means[v]:.3f}" if np.isfinite(means[v]) else "—",
             _fmt(vs_paper[v]) if v in vs_paper else ("(paper)" if v == paper else "—")] for v in grid]
    evidence = (f"Normalised final return on PushEnv-A per variant; {paper} − variant [95% CI]:\n\n"
                + _table(["variant", "mean", f"{paper} − variant"], rows))
    return Claim(number, statement, verdict, why, evidence)


def assess(final: pd.DataFrame, **kw: Any) -> list[Claim]:
    """All six claims from per-run normalised final returns (summary.final_scores)."""
    by_sweep = [*((c, COMPARISON) for c in claim_comparison(final, **kw)),
                (claim_terms(final, **kw), "ablation_terms"),
                (claim_optimum(final, 5, "ablation_skills", "K64", "number of skills", **kw),
                 "ablation_skills"),
                (claim_optimum(final, 6, "ablation_entropy", "H3", "target intra-skill entropy H̄",
                               **kw), "ablation_entropy")]
    return [gate_on_learning(claim, final, sweep) for claim, sweep in by_sweep]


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
        if c.evidence:
            out += [c.evidence, ""]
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
    out += [line for line in _rules_from_docstring()]
    return "\n".join(out).rstrip() + "\n"


def _mean_std(row: pd.Series) -> str:
    std = 0.0 if pd.isna(row["std"]) else float(row["std"])
    return f"{row['mean']:.2f} ± {std:.2f} (n={row['n']})"


def _rules_from_docstring() -> list[str]:
    doc = (__doc__ or "").split("The rules (pure functions, tested):", 1)[-1].strip()
    return ["The rules, verbatim from the generator:", "", "```", *doc.splitlines(), "```"]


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
    from slidebench.figures import spotcheck  # it reads this module's rules: imported here
    args = parse("report", __doc__.splitlines()[0], argv, lambda p: p.add_argument(
        "--spotcheck", type=Path, default=spotcheck.FOLDER,
        help="the paper-budget spot check's sweep folder, reported in its own section when it "
             f"holds runs (default: {spotcheck.FOLDER}/)"))
    frame = data.load_results(args.results)
    oracle = data.require_oracle(args.results)
    text = build(frame, oracle, args.results, sweeps_dir=args.sweeps,
                 allow_missing=args.allow_missing,
                 spotcheck=spotcheck.section(args.spotcheck, spotcheck.oracle_returns(oracle), [
                     p.relative_to(args.out).as_posix() for ext in ("png", "gif")
                     for p in sorted((args.out / "spotcheck").glob(f"*.{ext}"))]))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "REPORT.md"
    path.write_text(text)
    print(f"wrote {path}")
    return 0

