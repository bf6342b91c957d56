"""The paper-budget spot check (issue 15) as a section of paper/REPORT.md, from its runs only.

One seed of SLIDE and the baselines at `scale=paper` (sweeps/spotcheck.yaml, results in
results/paper/spotcheck): which runs exist and how far each got, the compute they used, what SLIDE's
pre-training learned (the numbers of `python -m slidebench.figures pretraining`), and the paper's
qualitative claims on the target tasks stated against that one seed. One seed gives directions, not
tests: every comparison says so, and a claim whose runs are not complete says "not run yet".
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from slidebench import results
from slidebench.figures import behaviour, feasibility, pretraining, skills, stats
from slidebench.figures.claims import COMPETITIVE_GAP, EQUIVALENCE_MARGIN  # their rules, one seed

FOLDER = Path("results/paper/spotcheck")
SUPERSEDED = Path("results/paper-legacy")   # spot checks of earlier code, kept as evidence
PROBES = Path("results/paper/probes")        # pre-training probes (paper/spotcheck-journal.md)
MULTI_MODE, SINGLE_MODE = "PushEnv-A", "PushEnv-B"
BASELINES = ("sac", "hrl", "uniform")
LEARNERS = {"sac/": "critic_loss", "skill/": "critic_loss", "dqn/": "loss"}
"""A target run's learners by metrics prefix (the flat SAC, the skills' SAC, pi_h's DQN), each
with its TD-loss metric."""


def _last_iteration(path: Path, phase: str) -> int:
    """The last logged iteration of `phase` in a run's metrics.jsonl (0 if none), read from the
    end: a paper-budget pre-training logs ~25k lines."""
    metrics = results.metrics_file(path)
    if metrics is None:
        return 0
    if metrics.suffix == ".gz":
        lines = results.read_text(metrics).splitlines()
    else:
        with metrics.open("rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 65536))
            lines = f.read().decode(errors="replace").splitlines()
    for line in reversed(lines):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if row.get("phase") == phase:
            return int(row["iteration"])
    return 0


def run_table(folder: Path) -> pd.DataFrame:
    """One row per run directory of the spot check: method, task (a family for pre-training),
    kind, state, iterations done and budgeted, hours (complete runs)."""
    rows = []
    for key, path in results.run_dirs(folder.parent):
        if key.sweep != folder.name:
            continue
        cfg = yaml.safe_load((path / "config.yaml").read_text()) if (path / "config.yaml").is_file() else {}
        pretrain = bool(cfg.get("pretrain_only"))
        budget = cfg.get("budget", {})
        seconds = results.status_info(path).get("seconds")
        evals = results.read_eval(path)
        done = (_last_iteration(path, "pretrain") if pretrain else
                int(evals["iteration"].max()) if not evals.empty else 0)
        rows.append({"method": key.method, "task": key.task,
                     "kind": "pre-training" if pretrain else "target stage",
                     "state": results.status(path),
                     "iterations": done,
                     "budget": int(budget.get("pretrain_iters" if pretrain else "target_iters", 0)),
                     "hours": round(float(seconds) / 3600, 2)
                     if isinstance(seconds, int | float) else None,
                     "path": path})
    return pd.DataFrame(rows, columns=["method", "task", "kind", "state", "iterations", "budget",
                                       "hours", "path"])


def pretraining_lines(summary: Mapping[str, Any], family: str) -> list[str]:
    """What one pre-training learned, in sentences with their numbers (from `pretraining.summary`)."""
    tail, conc = summary["tail"], summary["concentration"]
    tenth = f"{pretraining.TAIL_FRACTION:.0%}"
    chance = 1.0 / summary["n_skills"]
    held = tail.get("discriminator/heldout_accuracy", float("nan"))
    cats, goals = conc.get("object categories", {}), conc.get("goal locations", {})
    if summary["generator"] == "learned":
        generator = (f"- generator H(w|z): mean {tail['generator/entropy']:.2f} nats over skills "
                     f"(per skill at the end {summary['entropy']['min']:.2f} to "
                     f"{summary['entropy']['max']:.2f})"
                     f" against the target H̄ = {summary['target_entropy']:g} and the family "
                     f"maximum {summary['max_entropy']:.2f}; generator α {tail['generator/alpha']:.3f}")
    elif summary["generator"] == "partition":
        generator = (f"- no generator: each skill's tasks from its own fixed mode of W (a hard "
                     f"partition), H(w|z) {summary['entropy']['max']:.2f} against the family "
                     f"maximum {summary['max_entropy']:.2f}")
    else:
        generator = (f"- no generator: every skill's tasks from Uniform(W), H(w|z) at the family "
                     f"maximum {summary['max_entropy']:.2f}")
    rewarded = summary["rewarded_share"]
    lines = [f"**{summary['method']} on {family}** ({summary['source']}; means over the last "
             f"{tenth} of pre-training unless said):", generator,
             f"- held-out discriminator accuracy {held:.3f} against chance 1/K = {chance:.4f} "
             f"({held / chance:.1f}x chance; training batch {tail['discriminator/accuracy']:.3f})",
             f"- skills' SAC α {tail['skill/alpha']:.1e}, policy entropy {tail['skill/entropy']:.2f}",
             f"- feasibility: mean episode return {tail['return']:.4f}",
             f"- episodes that earned any reward: {rewarded['first']:.1%} of the first {tenth}, "
             f"{rewarded['last']:.1%} of the last {tenth}"]
    sac = summary.get("skill_sac") or {}
    if sac:
        lines.append(f"- skills' SAC over the run: α between {sac['alpha_min']:.1e} and "
                     f"{sac['alpha_max']:.1e}; critic loss peaked at {sac['critic_loss_max']:.3g} "
                     f"(around iteration {sac['critic_loss_max_at']:,.0f}), last "
                     f"{sac['critic_loss_last']:.3g}")
    if "episode_length" in summary:
        first, final = summary["episode_length"]["first"], summary["episode_length"]["last"]
        lines.append(f"- mean episode length {first:.1f} steps over the first {tenth} of the "
                     f"episodes, {final:.1f} over the last {tenth} (the horizon is 20; a table "
                     "collision ends an episode early)")
    if cats:
        lines.append(f"- object categories per skill: mean max p(value | z) {cats['mean_max_p']:.2f} "
                     f"against the uniform's {cats['uniform_max_p']:.2f}; "
                     f"{cats['share_max_p_at_least_0.9']:.0%} of (skill, parameter) pairs at p ≥ 0.9")
    if goals and "mean_std_fraction" in goals:
        lines.append(f"- goal locations per skill: mean std {goals['mean_std_fraction']:.3f} of the "
                     f"range against the uniform's {goals['uniform_std_fraction']:.3f}; "
                     f"{goals['share_std_at_most_0.5_uniform']:.0%} of pairs at most half the "
                     "uniform's")
    elif goals:
        lines.append(f"- destinations per skill: mean max p {goals['mean_max_p']:.2f} against the "
                     f"uniform's {goals['uniform_max_p']:.2f}")
    return lines


def skill_lines(run_dir: Path, oracle: Mapping[str, float]) -> list[str]:
    """How a pre-training run's skills did alone on each target they were rolled out on
    (`python -m slidebench.figures skills`, cached in the run directory); [] without a rollout."""
    out = []
    for path in sorted(run_dir.glob("skills-on-*.csv")):
        table = pd.read_csv(path, dtype={"fingerprint": str})
        if not table.empty:
            target = str(table["target"].iloc[0])
            out.append(skills.summary_line(table, skills.method_of(run_dir), oracle.get(target)))
    return out


def _complete_targets(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of complete target-stage runs."""
    return table[(table["kind"] == "target stage") & (table["state"] == "complete")]


def _evals(table: pd.DataFrame, method: str, task: str) -> pd.DataFrame | None:
    """The eval.csv of a complete target run, in iteration order (None when there is none)."""
    done = _complete_targets(table)
    row = done[(done["method"] == method) & (done["task"] == task)]
    return None if row.empty else results.read_eval(row["path"].iloc[0]).sort_values("iteration")


def _final(table: pd.DataFrame, method: str, task: str) -> float | None:
    """The final return (mean of the last evaluations, as the figures) of a complete target run."""
    evals = _evals(table, method, task)
    return None if evals is None else float(evals["average_return"].tail(stats.LAST_K).mean())


def _best(table: pd.DataFrame, method: str, task: str) -> tuple[float, int]:
    """The best evaluation round of a complete target run: its return and iteration."""
    evals = _evals(table, method, task)
    assert evals is not None, f"{method} on {task} is not complete"
    best = evals.loc[evals["average_return"].idxmax()]
    return float(best["average_return"]), int(best["iteration"])


def claim_lines(table: pd.DataFrame, oracle: Mapping[str, float]) -> list[str]:
    """The paper's target-task claims against the spot check's one seed. A claim whose runs are
    not all complete says which are missing, and is already settled against the seed when the
    complete ones refute it (SLIDE behind one baseline, or SAC not behind on the multi-mode
    target), whatever the missing ones show."""
    def final(method: str, task: str) -> float | None:
        return _final(table, method, task)

    def missing(*pairs: tuple[str, str]) -> str:
        return ", ".join(f"{m} on {t}" for m, t in pairs if final(m, t) is None)

    out = []
    slide_a = final("slide", MULTI_MODE)
    pairs = [("slide", MULTI_MODE), *((b, MULTI_MODE) for b in BASELINES)]
    done = [b for b in BASELINES if final(b, MULTI_MODE) is not None]
    if slide_a is None or not done:
        out.append(f"- SLIDE beats the baselines on {MULTI_MODE}: not run yet ({missing(*pairs)}).")
    else:
        tie = EQUIVALENCE_MARGIN * oracle.get(MULTI_MODE, float("nan"))
        standing = {b: "tied" if abs(slide_a - (final(b, MULTI_MODE) or 0.0)) < tie
                    else "SLIDE ahead" if slide_a > (final(b, MULTI_MODE) or 0.0)
                    else "SLIDE behind" for b in done}
        values = ", ".join(f"{b} {final(b, MULTI_MODE):.3f} ({standing[b]})" for b in done)
        behind = [b for b in done if standing[b] == "SLIDE behind"]
        tied = [b for b in done if standing[b] == "tied"]
        left = missing(*pairs)
        verdict = (f"not for this seed (behind {', '.join(behind)})"
                   + (", whatever the runs not made yet show" if left else "") if behind else
                   f"not decided until {left} {'is' if len(done) == len(BASELINES) - 1 else 'are'} complete"
                   if left else
                   f"not shown for this seed (tied with {', '.join(tied)})" if tied else
                   "holds for this seed")
        not_yet = f"; not run yet: {left}" if left else ""
        out.append(f"- SLIDE beats the baselines on {MULTI_MODE}: SLIDE {slide_a:.3f}, {values}"
                   f"{not_yet}; tied: within {EQUIVALENCE_MARGIN:g} of the oracle's return "
                   f"{oracle.get(MULTI_MODE, float('nan')):.2f}: {verdict}; one seed, so a "
                   "direction, not a test.")
        peaks = ", ".join(f"{m} {v:.3f} at {it:,}" for m, (v, it) in
                          ((m, _best(table, m, MULTI_MODE)) for m in ("slide", *done)))
        out.append(f"- Best evaluation round of each {MULTI_MODE} run (the final return above is "
                   f"the mean of the last {stats.LAST_K}, as in the figures, and can hide an "
                   f"earlier peak): {peaks}.")
    out.append(_sac_claim(final, oracle))
    return out


def _sac_claim(final: Callable[[str, str], float | None], oracle: Mapping[str, float]) -> str:
    """SAC competitive on the single-mode target and behind SLIDE on the multi-mode one: SLIDE's
    lead over SAC, as a share of the oracle's return, below `COMPETITIVE_GAP` on the first and at
    least that on the second. Either half refutes it alone."""
    claim = (f"- SAC competitive on the single-mode {SINGLE_MODE}, behind on the multi-mode "
             f"{MULTI_MODE}")
    gaps = {t: (slide - sac) / oracle[t] for t in (MULTI_MODE, SINGLE_MODE)
            if (slide := final("slide", t)) is not None and (sac := final("sac", t)) is not None}
    left = ", ".join(f"{m} on {t}" for t in (MULTI_MODE, SINGLE_MODE) for m in ("slide", "sac")
                     if final(m, t) is None)
    if len(gaps) == 2:
        holds = gaps[SINGLE_MODE] < COMPETITIVE_GAP <= gaps[MULTI_MODE]
        return (f"- SAC competitive on {SINGLE_MODE}, behind on {MULTI_MODE}: SLIDE - SAC = "
                f"{gaps[SINGLE_MODE]:.2f} and {gaps[MULTI_MODE]:.2f} of the oracle's return "
                f"(competitive below {COMPETITIVE_GAP}): "
                + ("holds" if holds else "does not hold") + " for this seed; one seed.")
    refuted = {t: gap for t, gap in gaps.items()
               if (gap < COMPETITIVE_GAP) == (t == MULTI_MODE)}
    if refuted:
        (task, gap), = refuted.items()
        return (f"{claim}: SLIDE - SAC = {gap:.2f} of the oracle's return on {task} (competitive "
                f"below {COMPETITIVE_GAP}): does not hold for this seed, whatever the runs not "
                f"made yet show ({left}); one seed.")
    return f"{claim}: not run yet ({left})."


def behaviour_lines(table: pd.DataFrame) -> list[str]:
    """What the policy of each complete target run does in its last evaluation round, from that
    round's recording (`behaviour`); [] when no complete run kept one."""
    rows = []
    for r in _complete_targets(table).itertuples():
        found = behaviour.of_run(r.path)
        if found is None:
            continue
        skills = ("–" if found.skills_used is None
                  else f"{found.skills_used} ({found.top_skill_share:.0%} on one)")
        rows.append(f"| {r.method} | {r.task} | {found.iteration:,} | {found.mean_return:.3f} | "
                    f"{found.moved_share:.0%} | {found.lowest_tip * 100:.1f} cm | "
                    f"{found.object_height * 100:.1f} cm | {skills} |")
    if not rows:
        return []
    return ["What each complete target run's greedy policy does in its last evaluation round "
            "(`results/.../recordings/eval-*.mcap`, the round's episodes; an object moved: its centre "
            f"ended more than {behaviour.MOVED * 1000:.0f} mm from its start; heights are medians "
            "over the episodes):", "",
            "| method | task | iteration | mean return | episodes that moved an object | fingertip's "
            "lowest point | highest object centre | skills pi_h chose |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |", *rows, ""]


def health_lines(table: pd.DataFrame) -> list[str]:
    """The learners of each complete target run over its target stage (the flat SAC, the
    skills' SAC, pi_h's DQN), and pi_h's values against what its episodes earned: a critic that
    diverged explains a curve better than any claim; [] when no complete run logged one."""
    rows, values = [], []
    for r in _complete_targets(table).itertuples():
        path = results.metrics_file(r.path)
        metrics = pretraining.read_metrics(path, "target") if path is not None else None
        if metrics is None or metrics.empty:
            continue
        for learner, loss in LEARNERS.items():
            health = pretraining.sac_health(metrics, learner, loss)
            if not health:
                continue
            alpha = (f"{health['alpha_min']:.1e} to {health['alpha_max']:.1e}"
                     if learner != "dqn/" else "–")
            rows.append(f"| {r.method} | {r.task} | {learner.rstrip('/')} | "
                        f"{health['critic_loss_median']:.3g} | {health['critic_loss_max']:.3g} at "
                        f"{health['critic_loss_max_at']:,.0f} | {health['critic_loss_last']:.3g} | "
                        f"{alpha} |")
        value = pi_h_values(metrics)
        if value:
            values.append(f"| {r.method} | {r.task} | {value['q_tail']:.3g} | {value['q_peak']:.3g} "
                          f"at {value['q_peak_at']:,.0f} | {value['return_tail']:.3g} | "
                          f"{value['bound']:.3g} |")
    out = []
    if rows:
        out += ["The learners of each complete target run over its target stage (means over bins "
                "of 1% of the run; sac: the flat baseline's SAC, skill: the skills' SAC, dqn: "
                "pi_h, whose TD loss stands in the critic-loss columns):", "",
                "| method | task | learner | critic loss, median bin | peak | last bin | α |",
                "| --- | --- | --- | --- | --- | --- | --- |", *rows, ""]
    if values:
        out += ["pi_h's values against what its episodes earned (`dqn/q_mean`, the mean Q of each "
                "update's batch of replayed steps, whose true value is the discounted rest of an "
                "episode's return, so a Q well above the training episodes' returns is "
                "overestimated; the return bound is the most the task can pay):", "",
                f"| method | task | Q, last {pretraining.TAIL_FRACTION:.0%} of the stage | peak bin "
                f"(1% of the run) | training episodes' mean return, last "
                f"{pretraining.TAIL_FRACTION:.0%} | return bound |",
                "| --- | --- | --- | --- | --- | --- |", *values, ""]
    return out


def pi_h_values(metrics: pd.DataFrame) -> dict[str, float]:
    """pi_h's batch-mean Q over a target stage's metrics: its mean over the last tenth, its peak
    bin of 1% and where, beside the training episodes' mean return over the last tenth and the
    return bound; {} for a run without pi_h."""
    if "dqn/q_mean" not in metrics or metrics["dqn/q_mean"].isna().all():
        return {}
    tail = pretraining.binned(metrics, pretraining.TAIL_FRACTION).iloc[-1]
    trend = pretraining.binned(metrics)
    peak = int(trend["dqn/q_mean"].idxmax())
    return {"q_tail": float(tail["dqn/q_mean"]), "q_peak": float(trend["dqn/q_mean"].max()),
            "q_peak_at": float(trend["iteration"].iloc[peak]),
            "return_tail": float(tail["return"]),
            "bound": float(metrics["dqn/return_bound"].dropna().iloc[-1])}


def pretraining_summaries(folder: Path) -> list[tuple[pretraining.PretrainingRun, dict[str, Any]]]:
    """The pre-training runs of a sweep folder that `pretraining` can read, with its summary."""
    out = []
    for path in run_table(folder).query("kind == 'pre-training'")["path"]:
        try:
            run = pretraining.read_run(path)
            out.append((run, pretraining.summary(run, *pretraining.load_generator(run))))
        except pretraining.NotAPretrainingRun:
            continue
    return out


def probe_lines(probes: Path, folder: Path) -> list[str]:
    """Each pre-training probe in `probes` beside the pre-trainings of its family in the spot
    check `folder`: how often their skills earned reward per bin, over the probe's span, and what
    the probe learned; [] without a probe."""
    out: list[str] = []
    found = pretraining_summaries(probes)
    references = [run for run, _ in pretraining_summaries(folder)] if found else []
    for probe, summary in found:
        peers = [run for run in references if run.family == probe.family]
        upto = int(probe.metrics["iteration"].max())
        width = min(feasibility.BIN, upto)          # a probe shorter than a bin: one bin
        frame = feasibility.trends([*peers, probe], width)
        out += [f"**Probe `{probe.path.as_posix()}`** ({feasibility.label(probe)}, "
                f"{upto:,} of {probe.pretrain_iters:,} pre-training iterations) beside the spot "
                f"check's {probe.family} pre-training over the same iterations "
                f"(bins of {width:,}):", "",
                *feasibility.table_lines(frame, probe.family, upto), "",
                *pretraining_lines(summary, probe.family), ""]
    return out


def section(folder: Path = FOLDER, oracle: Mapping[str, float] | None = None,
            images: Sequence[str] = (), superseded: Sequence[Path] = (),
            probes: Path | None = None, lab: Sequence[str] = ()) -> str:
    """The "Paper-budget spot check" section's markdown ('' when neither `folder` nor a
    `superseded` folder holds a run); `images`: its figures, as paths relative to the report;
    `lab`: the scale=lab subsection's lines (figures.budget.report_lines).
    Superseded folders hold spot checks made with earlier code: listed with what their
    pre-trainings learned, never held against the claims. `probes`: a folder of pre-training
    probes, each set beside the spot check's pre-training of its family (`probe_lines`)."""
    current = _runs(folder, oracle or {}, claims=True)
    old = [(f, text) for f in superseded if (text := _runs(f, {}, claims=False))]
    if not current and not old:
        return ""
    out = [current or ("No spot-check run at the current code yet (`python -m slidebench.sweep "
                       f"sweeps/spotcheck.yaml`, results in `{folder.as_posix()}`).")]
    out += [f"![{Path(image).stem}]({image})" for image in images]
    if current and lab:
        out += ["", "### A reduced scale chosen from it: `scale=lab`", "",
                "The smallest budget at which the spot check's orders between methods had "
                "appeared (issue 15; README, \"Paper-budget spot check\", has the rules).", "", *lab]
    probed = probe_lines(probes, folder) if probes is not None else []
    if probed:
        out += ["", "### Pre-training probes", "",
                "Pre-trainings that change one thing of SLIDE's to test a hypothesis about what "
                "its skills learned (paper/spotcheck-journal.md); not compared with the paper's claims.",
                "", *probed]
    for f, text in old:
        out += ["", f"### Superseded: `{f.as_posix()}`", "",
                "Made with earlier code, whose defects the README's \"Paper-budget spot check\" "
                "names (paper/spotcheck-journal.md has the account); not compared with the paper's "
                "claims.", "", text]
    return "\n".join(out)


def _runs(folder: Path, oracle: Mapping[str, float], claims: bool) -> str:
    """One spot-check folder's runs, what its pre-trainings learned and (with `claims`) the
    paper's claims against them; '' when it holds no run."""
    table = run_table(folder)
    if table.empty:
        return ""
    shown = table.drop(columns="path").fillna("–")
    rows = [[str(v) for v in r] for r in shown.itertuples(index=False)]
    hours = table.loc[table["state"] == "complete", "hours"].dropna().sum()
    out = [f"One seed at the paper's budget (`python -m slidebench.sweep sweeps/spotcheck.yaml`, "
           f"results in `{folder.as_posix()}`). Runs and how far each got ({hours:.1f} h of one "
           "core in the complete ones):", "",
           "| " + " | ".join(shown.columns) + " |", "| " + " | ".join("---" for _ in shown.columns) + " |",
           *("| " + " | ".join(r) + " |" for r in rows), ""]
    for run, summary in pretraining_summaries(folder):
        out += pretraining_lines(summary, run.family) + skill_lines(run.path, oracle) + [""]
    out += behaviour_lines(table) + health_lines(table)
    if claims:
        out += ["The paper's target-task claims against this one seed:", "",
                *claim_lines(table, oracle), ""]
    return "\n".join(out)


def superseded_folders(root: Path = SUPERSEDED) -> list[Path]:
    """The spot checks made with earlier code (`<root>/spotcheck*`), in name order."""
    return sorted(p for p in root.glob("spotcheck*") if p.is_dir()) if root.is_dir() else []


def oracle_returns(table: pd.DataFrame | None) -> dict[str, float]:
    """task -> oracle return, from the oracle table (empty without one)."""
    return {} if table is None else {str(k): float(v) for k, v in table["oracle_return"].items()}

