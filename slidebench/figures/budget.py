"""A reduced scale chosen by the paper-budget curves (issue 15's `scale=lab`), from results only.

`python -m slidebench.figures budget [--spotcheck results/paper/spotcheck] [--out paper/spotcheck]
[--gap G]`

The question a reduced scale must answer is the paper-budget run's: which method is ahead of which.
So the smallest budget that still answers it is read off the paper-budget spot check itself:

- target iterations: the first evaluation iteration T from which, on every target the spot check
  ran, every pair of methods stands as it stands at the full budget (ahead, behind, or tied
  within ORDER_GAP of the oracle's return), at every later evaluation too. A pair's standing at T
  uses the final statistic of the figures (mean of the last LAST_K evaluations up to T), so a
  run stopped at T would report it. Ties count: a scale that shows an order the full budget does
  not is as wrong as one that misses an order it does.
- pre-training iterations: the target curves start from skills pre-trained for the full budget, so
  they cannot say how short a pre-training may be. The proxy is the pre-training's own curves:
  the first iteration from which each of PRETRAIN_STATS, smoothed over a tenth of the run, stays
  within SETTLE of its total change from its final value (the paper's budget when there are no
  such curves). It is a proxy and is reported as one.
- evaluation episodes: the fewest per round for which each ordered pair's gap at T is at least
  two standard errors wide (Z) per side, from the per-episode spread the paper-budget rounds saw.

With one seed, all of this says where that seed's orders appeared, not where a 5-seed mean's
would: the output says so. Output: OUT/lab-scale.json (the choice and its evidence) and
OUT/lab-scale.yaml, a scale profile for slidebench/conf/scale/.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from slidebench import results
from slidebench.figures import PROG, data, pretraining, spotcheck, stats
from slidebench.figures.claims import EQUIVALENCE_MARGIN

NAME = "budget"
OUT = Path("paper/spotcheck")
PROFILE = Path("slidebench/conf/scale/lab.yaml")
"""Where the chosen profile is committed (`scale=lab`), copied from OUT/lab-scale.yaml."""
LAB_RESULTS = Path("results/lab")
"""Runs at scale=lab (`<results_dir>/lab/<sweep>/...`): the choice's validation and its measured cost."""
SWEEPS = ("comparison", "ablation_terms", "ablation_skills", "ablation_entropy")
"""The paper's sweeps (sweeps/<name>.yaml), projected at the chosen budget."""
SLOTS = (2, 64)        # this machine's cores, and a 64-core Slurm partition
ORDER_GAP = EQUIVALENCE_MARGIN
"""Two methods are tied when their final returns differ by less than this fraction of the oracle's
return: the report's equivalence margin (claims.py)."""
SETTLE = 0.2
"""A pre-training statistic has settled once its smoothed curve stays within this fraction of its
total change from its final value (our choice: g's α controller keeps H(w|z) swinging around H̄
by more than 10 % of its fall for the whole run)."""
SMOOTH_BINS = 10       # the smoothing window, in bins of 1 % of the run: 10 % of the run
PRETRAIN_STATS = ("generator/entropy", "discriminator/heldout_accuracy")
"""The pre-training curves that say g and q have converged (the skills' return is ~0 throughout)."""
Z = 1.96
EVAL_ROUNDS = 20       # our choice: evaluation rounds of a lab target run (the paper's has 80)
MIN_EPISODES = 10      # our choice: fewer makes one round's mean a coin flip on sparse rewards
ROUND_TO = 10_000      # budgets are multiples of the paper's evaluation period


class NoOrderingError(ValueError):
    """No pair of methods differs at the paper's budget: the curves cannot choose a scale."""


@dataclass(frozen=True)
class Standing:
    """Method `a` against `b` on `task`: +1 ahead, -1 behind, 0 tied (within the gap)."""

    task: str
    a: str
    b: str
    sign: int
    difference: float        # a - b, in return units, at the full budget


@dataclass(frozen=True)
class Choice:
    """The chosen budget and the evidence for each number."""

    pretrain_iters: int
    target_iters: int
    eval_every: int
    eval_episodes: int
    standings: list[Standing]
    target_settled: dict[str, int]
    pretrain_settled: dict[str, dict[str, int]]
    paper: dict[str, int]

    def profile(self) -> dict[str, Any]:
        """The budget block of a scale profile."""
        return {"pretrain_iters": self.pretrain_iters, "target_iters": self.target_iters,
                "eval_every": self.eval_every, "eval_episodes": self.eval_episodes,
                "checkpoint_every": self.eval_every}


def round_up(value: float, step: int = ROUND_TO) -> int:
    """`value` rounded up to a multiple of `step` (at least one step)."""
    return max(step, int(math.ceil(value / step)) * step)


def eval_period(target: int, rounds: int = EVAL_ROUNDS, step: int = 1000) -> int:
    """The evaluation period of a lab target run: a multiple of `step` that divides `target`
    (so the last round is at the end), giving at least `rounds` rounds where it can."""
    every = max(step, target // rounds // step * step)
    while target % every:
        every -= step
    return max(every, step)


def final_at(curve: pd.DataFrame, iteration: int, last_k: int = stats.LAST_K) -> float:
    """The figures' final return of a run stopped at `iteration`: the mean of its last `last_k`
    evaluations at or before it."""
    seen = curve[curve["iteration"] <= iteration].sort_values("iteration")
    if seen.empty:
        raise ValueError(f"no evaluation at or before iteration {iteration}")
    return float(seen["average_return"].tail(last_k).mean())


def sign(difference: float, gap: float) -> int:
    """+1, -1 or 0 (tied): a difference smaller than `gap` is no order."""
    return 0 if abs(difference) < gap else (1 if difference > 0 else -1)


def standings(curves: Mapping[str, pd.DataFrame], task: str, iteration: int, gap: float,
              last_k: int = stats.LAST_K) -> list[Standing]:
    """Every pair of methods' standing on one task at `iteration` (methods in sorted order)."""
    finals = {m: final_at(c, iteration, last_k) for m, c in curves.items()}
    names = sorted(finals)
    return [Standing(task, a, b, sign(finals[a] - finals[b], gap), finals[a] - finals[b])
            for i, a in enumerate(names) for b in names[i + 1:]]


def settled_iteration(curves: Mapping[str, pd.DataFrame], task: str, gap: float,
                      last_k: int = stats.LAST_K) -> tuple[int, list[Standing]]:
    """The first evaluation iteration from which every pair stands as at the last one common to
    all curves, at every later iteration too; and the standings there."""
    common = sorted(set.intersection(*(set(c["iteration"]) for c in curves.values())))
    if not common:
        raise ValueError(f"{task}: the runs share no evaluation iteration")
    full = standings(curves, task, common[-1], gap, last_k)
    want = [s.sign for s in full]
    settled = common[-1]
    for it in reversed(common):
        if [s.sign for s in standings(curves, task, it, gap, last_k)] != want:
            break
        settled = it
    return int(settled), full


def trend_settled(trend: pd.Series, iterations: pd.Series, settle: float = SETTLE) -> int:
    """The first iteration from which `trend` stays within `settle` of its total change (first to
    last value) from its last value; the first iteration for a flat trend."""
    values = trend.to_numpy(dtype=float)
    its = iterations.to_numpy(dtype=float)
    keep = ~pd.isna(values)
    values, its = values[keep], its[keep]
    if len(values) == 0:
        raise ValueError(f"{trend.name}: never logged")
    band = settle * abs(values[-1] - values[0])
    inside = abs(values - values[-1]) <= band
    first = len(values) - 1
    while first > 0 and inside[first - 1]:
        first -= 1
    return int(its[first])


def pretrain_settled(metrics: pd.DataFrame, names: Sequence[str] = PRETRAIN_STATS,
                     settle: float = SETTLE) -> dict[str, int]:
    """Per statistic, the iteration its pre-training curve settled at (binned as the pre-training
    figure, then a trailing mean over SMOOTH_BINS bins)."""
    trend = pretraining.binned(metrics)
    missing = [n for n in names if n not in trend]
    if missing:
        raise ValueError(f"pre-training metrics lack {', '.join(missing)}")
    smooth = trend[list(names)].rolling(SMOOTH_BINS, min_periods=1).mean()
    return {n: trend_settled(smooth[n], trend["iteration"], settle) for n in names}


def eval_episodes(curves: Mapping[tuple[str, str], pd.DataFrame], ordered: Sequence[Standing],
                  iteration: int, most: int, last_k: int = stats.LAST_K) -> int:
    """The fewest episodes per evaluation round for which every ordered pair's gap at `iteration`
    spans Z standard errors of each side's final statistic (the mean of last_k rounds), from
    the per-episode std of the rounds up to it; between MIN_EPISODES and `most`."""
    need = float(MIN_EPISODES)
    for s in ordered:
        spread = 0.0
        for m in (s.a, s.b):
            seen = curves[(s.task, m)]
            spread += float(seen[seen["iteration"] <= iteration]["std_return"].tail(last_k).mean()) ** 2
        gap = abs(final_at(curves[(s.task, s.a)], iteration, last_k)
                  - final_at(curves[(s.task, s.b)], iteration, last_k))
        if gap > 0:
            need = max(need, (2 * Z) ** 2 * spread / (last_k * gap ** 2))
    return int(min(most, math.ceil(need)))


def choose(curves: Mapping[tuple[str, str], pd.DataFrame], oracle: Mapping[str, float],
           pretrain_metrics: Mapping[str, pd.DataFrame], paper: Mapping[str, int],
           gap: float = ORDER_GAP) -> Choice:
    """The lab budget from the target curves ((task, method) -> eval.csv frame), the oracle's
    return per task, the pre-training metrics per family and the paper's budget block."""
    by_task: dict[str, dict[str, pd.DataFrame]] = {}
    for (task, method), curve in curves.items():
        by_task.setdefault(task, {})[method] = curve
    all_standings, settled = [], {}
    for task, runs in sorted(by_task.items()):
        if len(runs) < 2:
            continue
        if task not in oracle:
            raise ValueError(f"{task}: no oracle return (run `python -m slidebench.figures oracle`)")
        settled[task], full = settled_iteration(runs, task, gap * oracle[task])
        all_standings += full
    if not settled:
        raise NoOrderingError("no task has two complete target runs: the curves cannot "
                              "choose a scale")
    ordered = [s for s in all_standings if s.sign != 0]
    if not ordered:
        raise NoOrderingError(
            "no pair of methods differs by " f"{gap:g} of the oracle's return at the paper's budget "
            f"on {', '.join(settled)}: the curves cannot "
            "choose a scale")
    target = round_up(max(settled.values()), int(paper["eval_every"]))
    pre = {family: pretrain_settled(frame) for family, frame in sorted(pretrain_metrics.items())}
    settled_pre = [v for d in pre.values() for v in d.values()]
    # no pre-training curves, no proxy: keep the paper's pre-training budget
    pretrain = round_up(max(settled_pre)) if settled_pre else int(paper["pretrain_iters"])
    every = eval_period(target)
    episodes = eval_episodes(curves, ordered, target, int(paper["eval_episodes"]))
    return Choice(min(pretrain, int(paper["pretrain_iters"])), target, every, episodes,
                  all_standings, settled, pre, dict(paper))


def read_spotcheck(folder: Path) -> tuple[dict[tuple[str, str], pd.DataFrame],
                                          dict[str, pd.DataFrame], dict[str, int]]:
    """The spot check's target curves ((task, method) -> eval.csv), SLIDE's pre-training metrics
    per family and the budget the runs ran at; FileNotFoundError naming any unfinished run."""
    table = spotcheck.run_table(folder)
    if table.empty:
        raise data.NoResultsError([folder.name], folder.parent)
    unfinished = table[table["state"] != "complete"]
    if not unfinished.empty:
        names = ", ".join(f"{r.method} on {r.task} ({r.state})" for r in unfinished.itertuples())
        raise FileNotFoundError(f"{folder}: runs not complete: {names} (finish them with "
                                f"`python -m slidebench.sweep sweeps/{folder.name}.yaml`)")
    curves: dict[tuple[str, str], pd.DataFrame] = {}
    metrics: dict[str, pd.DataFrame] = {}
    paper: dict[str, int] = {}
    for row in table.itertuples():
        if row.kind == "target stage":
            curves[(row.task, row.method)] = results.read_eval(row.path)
        elif row.method == "slide":
            metrics[row.task] = pretraining.read_run(row.path).metrics
        paper = paper or yaml.safe_load((row.path / "config.yaml").read_text())["budget"]
    return curves, metrics, paper


def describe(choice: Choice, oracle: Mapping[str, float]) -> list[str]:
    """The choice in sentences, with the one-seed caveat."""
    lines = [f"target iterations {choice.target_iters:,} (paper {choice.paper['target_iters']:,}): "
             "every pair of methods stands as at the paper's budget from "
             + ", ".join(f"{k} {v:,}" for k, v in choice.target_settled.items()) + " on.",
             f"pre-training iterations {choice.pretrain_iters:,} (paper "
             f"{choice.paper['pretrain_iters']:,}): the pre-training curves settled (within "
             f"{SETTLE:g} of their change) at "
             + "; ".join(f"{fam}: " + ", ".join(f"{k} {v:,}" for k, v in d.items())
                         for fam, d in choice.pretrain_settled.items())
             + " (a proxy: the target runs started from full-budget skills).",
             f"evaluation: {choice.eval_episodes} episodes every {choice.eval_every:,} iterations "
             f"(paper {choice.paper['eval_episodes']} every {choice.paper['eval_every']:,}).",
             "Standings at the paper's budget (gap "
             f"{ORDER_GAP:g} of the oracle's return): "
             + "; ".join(f"{s.task}: {s.a} {'>' if s.sign > 0 else '<' if s.sign < 0 else '='} "
                         f"{s.b} ({s.difference / oracle[s.task]:+.2f})" for s in choice.standings)
             + ".",
             "One seed: these are where this seed's orders appeared, not a 5-seed mean's."]
    return lines


def profile_text(choice: Choice, source: str) -> str:
    """A scale profile for slidebench/conf/scale/lab.yaml, its header saying where it came from."""
    budget = ", ".join(f"{k}: {v}" for k, v in choice.profile().items())
    return ("# @package _global_\n"
            "scale: lab   # this profile's name: results of a sweep land in <results_dir>/lab/\n"
            f"# Chosen by `python -m slidebench.figures budget` from {source} (one seed at the\n"
            "# paper's budget): the smallest budget at which its orders between methods had appeared\n"
            "# (paper/spotcheck/lab-scale.json has the evidence).\n"
            f"budget: {{{budget}}}\n"
            "method:\n"
            "  stage: {replay_capacity: 1000000, warmup: 5000}\n"
            "compile: true\n")


VALIDATED_KEYS = ("pretrain_iters", "target_iters", "eval_every", "eval_episodes")
"""The budget keys a validation run must share with the choice: the ones that shape its curve or
its skills (checkpoints do not)."""


def budget_differences(run: Path, choice: Choice) -> list[str]:
    """Where the budget a lab run was made with differs from the choice, as "key X there, Y chosen"."""
    made = (yaml.safe_load((run / "config.yaml").read_text()) or {}).get("budget", {})
    wanted = choice.profile()
    return [f"{k} {made.get(k)} there, {wanted[k]} chosen" for k in VALIDATED_KEYS
            if made.get(k) != wanted[k]]


def validation_lines(choice: Choice, curves: Mapping[tuple[str, str], pd.DataFrame],
                     lab: Mapping[tuple[str, str], pd.DataFrame], oracle: Mapping[str, float],
                     gap: float = ORDER_GAP) -> list[str]:
    """Each lab target run against the paper-budget curves stopped at the chosen target budget: its
    final return beside its paper-budget run's there, and whether it stands against every other
    method's paper-budget run there as at the paper's budget."""
    full = {(s.task, s.a, s.b): s.sign for s in choice.standings}
    lines = []
    for (task, method), run in sorted(lab.items()):
        if task not in oracle or (task, method) not in curves:
            continue
        mine = float(run.sort_values("iteration")["average_return"].tail(stats.LAST_K).mean())
        paper_at = final_at(curves[(task, method)], choice.target_iters)
        held: list[str] = []
        broken: list[str] = []
        for (t, other), curve in sorted(curves.items()):
            if t != task or other == method:
                continue
            a, b = sorted((method, other))
            diff = mine - final_at(curve, choice.target_iters)
            ok = sign(diff if a == method else -diff, gap * oracle[task]) == full[(task, a, b)]
            (held if ok else broken).append(other)
        verdict = (f"stands as at the paper's budget against {', '.join(held)}" if held else "")
        verdict += ("; " if held and broken else "") + (
            f"does not against {', '.join(broken)}" if broken else "")
        lines.append(f"- {method} on {task} at scale=lab: final return {mine:.3f} against "
                     f"{paper_at:.3f} for its paper-budget run stopped at "
                     f"{choice.target_iters:,}" + (f"; it {verdict}" if verdict else "") + ".")
    return lines


def projection_lines(choice: Choice, rates: Mapping[tuple[str, str], float],
                     sweeps_dir: Path = Path("sweeps"), slots: Sequence[int] = SLOTS) -> list[str]:
    """Each paper sweep at the chosen budget: jobs, core-hours and wall time on each slot count,
    every job priced by the measured cost per iteration of its method and kind."""
    # planning a sweep imports hydra, torch and the methods: only here, not for the figure
    from slidebench.sweep import projection
    from slidebench.sweep.__main__ import prepare

    budget = [f"budget.{k}={v}" for k, v in choice.profile().items()]
    rows = []
    for name in SWEEPS:
        path = sweeps_dir / f"{name}.yaml"
        if not path.is_file():
            continue
        _, plan = prepare(str(path), ["scale=paper", *budget])
        try:
            priced = projection.price(plan, rates)
        except ValueError as err:      # no complete run of a kind the sweep has
            return [f"No projection: {err}."]
        spans = [projection.makespan(plan, priced.seconds, n) / 3600 for n in slots]
        assumed = ", ".join(f"{m} {_kind(k)}" for m, k in priced.assumed) or "–"
        rows.append(f"| {name} | {len(plan)} | {priced.core_hours:.1f} | "
                    + " | ".join(f"{h:.1f}" for h in spans) + f" | {assumed} |")
    head = ("| sweep | jobs | core-hours | " + " | ".join(f"h on {n} cores" for n in slots)
            + " | priced at the slowest of its kind |")
    return [head, "|" + " --- |" * (len(slots) + 4), *rows] if rows else []


def _kind(kind: str) -> str:
    """A projection kind ("pretrain" | "run") in the report's words."""
    return "pre-training" if kind == "pretrain" else "target"


def _measured(rates: Mapping[tuple[str, str], float], where: str) -> str:
    return ", ".join(f"{m} {_kind(k)} {1000 * r:.1f} ms"
                     for (m, k), r in sorted(rates.items())) + f" ({where})"


def report_lines(folder: Path, oracle: Mapping[str, float], lab_root: Path = LAB_RESULTS,
                 profile: Path = PROFILE, sweeps_dir: Path = Path("sweeps")) -> list[str]:
    """The report's "scale=lab" subsection: the choice the spot check makes (or why it makes
    none yet), whether the committed profile is that choice, its validation runs at scale=lab,
    and each paper sweep's projected cost at it."""
    from slidebench.sweep import projection

    try:
        curves, metrics, paper = read_spotcheck(folder)
        choice = choose(curves, oracle, metrics, paper)
    except (FileNotFoundError, ValueError) as err:   # NoOrderingError is a ValueError
        committed = (yaml.safe_load(profile.read_text()) or {}).get("budget") if profile.is_file() else None
        return [f"Not chosen yet: {err}."] + ([
            "", f"`{profile.as_posix()}` holds {committed}, an earlier choice: it stands until "
            "the spot check chooses again."] if committed is not None else [])
    lines = [f"`python -m slidebench.figures budget` on `{folder.as_posix()}` chooses "
             + ", ".join(f"{k} {v:,}" for k, v in choice.profile().items()) + ":", "",
             *(f"- {line}" for line in describe(choice, oracle)), ""]
    committed = (yaml.safe_load(profile.read_text()) or {}).get("budget") if profile.is_file() else None
    lines.append(f"`{profile.as_posix()}` " + (
        "is this choice." if committed == choice.profile() else
        f"holds {committed}, not this choice: copy `{OUT.as_posix()}/lab-scale.yaml` there."
        if committed is not None else f"does not exist yet: copy `{OUT.as_posix()}/lab-scale.yaml` there."))
    lab_folder = lab_root / folder.name
    done = [r for r in spotcheck.run_table(lab_folder).itertuples()
            if r.kind == "target stage" and r.state == "complete"] if lab_folder.is_dir() else []
    differs = {r.path: budget_differences(r.path, choice) for r in done}
    lab = {(r.task, r.method): results.read_eval(r.path) for r in done if not differs[r.path]}
    checked = validation_lines(choice, curves, lab, oracle)
    lines += ["", *checked] if checked else [
        "", f"No complete target run at scale=lab under `{lab_folder.as_posix()}` validates it yet "
        f"(`python -m slidebench.sweep sweeps/{folder.name}.yaml scale=lab methods=[sac] "
        "tasks=[PushEnv-A]`)."]
    elsewhere = [f"- {r.method} on {r.task} at scale=lab was made at another profile "
                 f"({'; '.join(differences)}): it validates that profile, not this choice."
                 for r in done if (differences := differs[r.path])]
    lines += ["", *elsewhere] if elsewhere else []
    paper_rates = projection.measured_rates(folder.parent)
    lab_rates = projection.measured_rates(lab_root) if lab_root.is_dir() else {}
    table = projection_lines(choice, {**paper_rates, **lab_rates}, sweeps_dir)
    if table:
        sources = [_measured(lab_rates, "scale=lab runs")] if lab_rates else []
        rest = {k: v for k, v in paper_rates.items() if k not in lab_rates}
        sources += [_measured(rest, "paper-budget runs, their denser evaluations included")] if rest else []
        lines += ["", "Each paper sweep from scratch at this budget, every job priced by the measured "
                  "seconds per iteration of its method and kind: " + "; ".join(sources) + ".",
                  "", *table]
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog=f"{PROG} {NAME}", description=__doc__.splitlines()[0])
    p.add_argument("--spotcheck", type=Path, default=spotcheck.FOLDER,
                   help=f"the paper-budget sweep folder (default: {spotcheck.FOLDER})")
    p.add_argument("--out", type=Path, default=OUT, help=f"output folder (default: {OUT})")
    p.add_argument("--gap", type=float, default=ORDER_GAP,
                   help=f"ties: a smaller difference, as a fraction of the oracle's return "
                        f"(default: {ORDER_GAP:g})")
    args = p.parse_args(argv)
    curves, metrics, paper = read_spotcheck(args.spotcheck)
    oracle = spotcheck.oracle_returns(data.require_oracle(args.spotcheck))
    try:
        choice = choose(curves, oracle, metrics, paper, args.gap)
    except NoOrderingError as err:
        print(f"{PROG} {NAME}: {err}", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    summary = describe(choice, oracle)
    report = {"choice": choice.profile(), "paper": choice.paper,
              "target_settled": choice.target_settled, "pretrain_settled": choice.pretrain_settled,
              "standings": [asdict(s) for s in choice.standings],
              "rules": {"order_gap": args.gap, "settle": SETTLE, "z": Z,
                        "eval_rounds": EVAL_ROUNDS, "min_episodes": MIN_EPISODES},
              "summary": summary}
    (args.out / "lab-scale.json").write_text(json.dumps(report, indent=1) + "\n")
    (args.out / "lab-scale.yaml").write_text(profile_text(choice, args.spotcheck.as_posix()))
    print("\n".join(summary))
    print(f"wrote {args.out / 'lab-scale.json'} and {args.out / 'lab-scale.yaml'}")
    return 0
