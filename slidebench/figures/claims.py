"""The paper's six qualitative claims: thresholds, decision rules and the evidence they rest on.

Pure functions over data (no markdown; report.py renders what this module decides). Every claim
gets a plain verdict, "reproduced", "not reproduced" or "inconclusive", from an explicit rule over
95% stratified bootstrap CIs of oracle-normalised final returns (stats.py). A difference "D = A - B"
is the difference of task-averaged means with its CI; "D > 0" (`better`) means the whole CI lies
above 0 and D is at least MIN_EFFECT, "D < 0" (`worse`) the mirror image: a difference must be both
significant and large enough to matter. Before any rule, a claim whose sweep has no run reaching
LEARNED of the oracle's return is inconclusive (`gate_on_learning`): its methods are compared at
the floor, where nothing has learned (the why still says what the rule alone would say). A claim
that would be reproduced with some of its targets or variants lacking results is inconclusive too.
RULES states the rules in words (REPORT.md quotes it); `verdict_*` are the rules themselves,
`assess` computes every claim's evidence (`Claim.evidence`) from the per-run final scores.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping, Sequence
from enum import StrEnum
from typing import Any

import numpy as np
import pandas as pd

from slidebench.figures import data, stats
from slidebench.figures.data import ABLATION_TASK, ABLATIONS, COMPARISON, TARGETS
from slidebench.figures.stats import Interval

COMPETITIVE_GAP = 0.25
"""SAC is competitive on a target when the CI of SLIDE - SAC lies below this (claim 2)."""
EQUIVALENCE_MARGIN = 0.1
""""No better" means the difference's CI lies below this margin (claim 3)."""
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

RULES = f"""\
1. SLIDE beats every baseline on every target. D = SLIDE - baseline per (target, baseline).
   Reproduced if D > 0 for every pair; not reproduced if D < 0 for any pair; else inconclusive.
2. SAC is competitive only on the single-mode targets ({", ".join(SINGLE_MODE)}). Gap G = SLIDE - SAC
   per target; SAC is "competitive" on a target if G's CI lies below COMPETITIVE_GAP ({COMPETITIVE_GAP:g} of the
   oracle return), "not competitive" if it lies above it. Reproduced if SAC is competitive on every
   single-mode target and not competitive on every other; not reproduced if any target is
   classified the other way; else inconclusive.
3. DIAYN and DADS are no better than HRL. D = X - HRL over all targets, for X in DIAYN, DADS.
   Reproduced if every D's CI lies below EQUIVALENCE_MARGIN ({EQUIVALENCE_MARGIN:g}): neither is better by a
   meaningful margin; not reproduced if any D's CI lies above the margin; else inconclusive.
4. Removing any objective term costs return on {ABLATION_TASK}, intra-skill diversity most. Cost
   C_v = full - v for each ablated variant v; excess E_v = v - no_intra for the two other ablations.
   Reproduced if every C_v > 0 and every E_v > 0; not reproduced if any C_v < 0 or any E_v < 0;
   else inconclusive.
5. The best number of skills is near 64; 6. the best H̄ is near 3. With p the paper's value, N its
   neighbours on our grid and the grid's two ends: D_v = p - v. Not reproduced if some v outside
   {{p}} ∪ N has D_v < 0 (a value far from the paper's is significantly better); reproduced if the
   variant with the highest mean is in {{p}} ∪ N and D_v > 0 for both ends (an interior optimum at or
   beside p); else inconclusive.

With 5 seeds a percentile bootstrap CI is narrow-ish (it ignores the uncertainty of the spread
itself), so "reproduced" here means "consistent with the claim at this scale and seed count", not
a proof; and at a scale far below the paper's a "not reproduced" may only mean "not yet learned"."""  # noqa: E501
"""The rules in words, as REPORT.md quotes them (the thresholds filled in from the constants)."""


class Verdict(StrEnum):
    """The three plain outcomes of a claim."""

    REPRODUCED = "reproduced"
    NOT_REPRODUCED = "not reproduced"
    INCONCLUSIVE = "inconclusive"


# ---------------------------------------------------------------------------------------------
# Evidence: what each claim's verdict was decided from, as data (report.py draws its tables)


@dataclasses.dataclass(frozen=True)
class BeatsAll:
    """Claim 1: `diffs[(target, baseline)]` = SLIDE - baseline, for the targets with results."""

    tasks: tuple[str, ...]
    diffs: Mapping[tuple[str, str], Interval]


@dataclasses.dataclass(frozen=True)
class SacGaps:
    """Claim 2: `gaps[target]` = SLIDE - SAC."""

    gaps: Mapping[str, Interval]


@dataclasses.dataclass(frozen=True)
class VersusHRL:
    """Claim 3: `diffs[method label]` = method - HRL over `n_tasks` targets."""

    n_tasks: int
    diffs: Mapping[str, Interval]


@dataclasses.dataclass(frozen=True)
class TermCosts:
    """Claim 4: `costs[v]` = full - v per ablated variant with results; `excess[v]` = v - no_intra."""

    ablated: tuple[str, ...]
    costs: Mapping[str, Interval]
    excess: Mapping[str, Interval]


@dataclasses.dataclass(frozen=True)
class Optimum:
    """Claims 5, 6: the mean per variant of `grid` (NaN without results) and `paper` - v."""

    paper: str
    grid: tuple[str, ...]
    means: Mapping[str, float]
    vs_paper: Mapping[str, Interval]


Evidence = BeatsAll | SacGaps | VersusHRL | TermCosts | Optimum


@dataclasses.dataclass(frozen=True)
class Claim:
    """One of the paper's claims with its verdict, why, and the numbers it was decided from."""

    number: int
    statement: str
    verdict: Verdict
    why: str
    evidence: Evidence | None = None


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


def competitiveness(gap: Interval, threshold: float = COMPETITIVE_GAP) -> str:
    """What SAC is on a target with gap SLIDE - SAC: "competitive", "not competitive" or "unclear"."""
    return "competitive" if gap.below(threshold) else "not competitive" if gap.above(threshold) else "unclear"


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


def unless_lacking(verdict: Verdict, why: str, lacking: bool, what: str) -> tuple[Verdict, str]:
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


# ---------------------------------------------------------------------------------------------
# The claims from the per-run final scores


def _matrix(final: pd.DataFrame, sweep: str, by: str, key: str, tasks: Sequence[str]) -> np.ndarray:
    sub = final[(final["sweep"] == sweep) & (final[by] == key)]
    return stats.score_matrices(sub, by=by, keys=[key], tasks=tasks)[key] if not sub.empty else \
        np.full((0, len(tasks)), np.nan)


def _has(matrix: np.ndarray) -> bool:
    return bool(np.isfinite(matrix).any())


def _inconclusive(number: int, statement: str, why: str) -> Claim:
    return Claim(number, statement, Verdict.INCONCLUSIVE, why)


def claim_comparison(final: pd.DataFrame, **kw: Any) -> list[Claim]:
    """Claims 1-3 from the comparison sweep's per-run normalised final returns."""
    s1 = "SLIDE beats every baseline on every target."
    s2 = f"SAC is competitive only on the single-mode targets ({', '.join(SINGLE_MODE)})."
    s3 = "DIAYN and DADS are no better than HRL."
    tasks = [t for t in TARGETS if t in set(final.loc[final["sweep"] == COMPARISON, "task"])]
    if not tasks:
        why = "the comparison sweep has no complete runs"
        return [_inconclusive(1, s1, why), _inconclusive(2, s2, why), _inconclusive(3, s3, why)]
    per_task = {(m, t): _matrix(final, COMPARISON, "method", m, [t]) for m in data.METHODS for t in tasks}
    diffs = {(t, b): stats.difference_interval(per_task["slide", t], per_task[b, t], **kw)
             for t in tasks for b in BASELINES if _has(per_task["slide", t]) and _has(per_task[b, t])}
    v1, why1 = unless_lacking(*verdict_beats_all(diffs), len(diffs) < len(TARGETS) * len(BASELINES),
                              "some (target, method) pairs have no results")
    claims = [Claim(1, s1, v1, why1, BeatsAll(tuple(tasks), diffs))]

    gaps = {t: diffs[t, "sac"] for t in tasks if (t, "sac") in diffs}
    v2, why2 = unless_lacking(*verdict_sac_single_mode(gaps), len(gaps) < len(TARGETS),
                              "some targets have no SLIDE or SAC results")
    claims.append(Claim(2, s2, v2, why2, SacGaps(gaps)))

    hrl = _matrix(final, COMPARISON, "method", "hrl", tasks)
    diffs3 = {}
    for m in ("diayn", "dads"):
        x = _matrix(final, COMPARISON, "method", m, tasks)
        if _has(x) and _has(hrl) and np.isfinite(x).any(axis=0).all() and np.isfinite(hrl).any(axis=0).all():
            diffs3[data.METHOD_LABELS.get(m, m)] = stats.difference_interval(x, hrl, **kw)
    v3, why3 = unless_lacking(*verdict_no_better(diffs3), len(tasks) < len(TARGETS),
                              "some targets have no results") if len(diffs3) == 2 else \
        (Verdict.INCONCLUSIVE, "DIAYN, DADS or HRL lack results on some target")
    claims.append(Claim(3, s3, v3, why3, VersusHRL(len(tasks), diffs3)))
    return claims


def claim_terms(final: pd.DataFrame, **kw: Any) -> Claim:
    """Claim 4 from the ablation_terms sweep."""
    statement = (f"Removing any objective term costs return on {ABLATION_TASK}, and removing intra-skill "
                 "diversity costs most.")
    sweep = "ablation_terms"
    mats = {v: _matrix(final, sweep, "variant", v, [ABLATION_TASK]) for v in ABLATIONS[sweep]}
    if not _has(mats[TERMS_FULL]) or not any(_has(m) for v, m in mats.items() if v != TERMS_FULL):
        return _inconclusive(4, statement, "the ablation_terms sweep has too few complete runs")
    ablated = [v for v in ABLATIONS[sweep] if v != TERMS_FULL and _has(mats[v])]
    costs = {v: stats.difference_interval(mats[TERMS_FULL], mats[v], **kw) for v in ablated}
    excess = ({v: stats.difference_interval(mats[v], mats[TERMS_INTRA], **kw)
               for v in ablated if v != TERMS_INTRA} if TERMS_INTRA in ablated else {})
    verdict, why = unless_lacking(*verdict_terms(costs, excess),
                                  len(ablated) < len(ABLATIONS[sweep]) - 1,
                                  "some variants have no results")
    return Claim(4, statement, verdict, why, TermCosts(tuple(ablated), costs, excess))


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
    verdict, why = unless_lacking(*verdict_optimum(means, vs_paper, paper, near, edges),
                                  len(vs_paper) < len(grid) - 1, "some variants have no results")
    return Claim(number, statement, verdict, why, Optimum(paper, tuple(grid), means, vs_paper))


def assess(final: pd.DataFrame, **kw: Any) -> list[Claim]:
    """All six claims from per-run normalised final returns (summary.final_scores)."""
    by_sweep = [*((c, COMPARISON) for c in claim_comparison(final, **kw)),
                (claim_terms(final, **kw), "ablation_terms"),
                (claim_optimum(final, 5, "ablation_skills", "K64", "number of skills", **kw),
                 "ablation_skills"),
                (claim_optimum(final, 6, "ablation_entropy", "H3", "target intra-skill entropy H̄",
                               **kw), "ablation_entropy")]
    return [gate_on_learning(claim, final, sweep) for claim, sweep in by_sweep]
