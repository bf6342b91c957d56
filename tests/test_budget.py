"""Choosing scale=lab from paper-budget curves: where the orders between methods settle."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import synthetic_results as synthetic
import yaml

from slidebench.figures import budget
from slidebench.figures.__main__ import main as figures_main

PAPER = {"pretrain_iters": 500_000, "target_iters": 800_000, "eval_every": 10_000,
         "eval_episodes": 50, "checkpoint_every": 10_000}
ITERS = np.arange(0, 800_001, 10_000)


def curve(level: float, start: int, std: float = 0.5) -> pd.DataFrame:
    """An eval.csv that is 0 before `start` and `level` from it on."""
    values = np.where(start <= ITERS, level, 0.0)
    return pd.DataFrame({"iteration": ITERS, "average_return": values, "std_return": std,
                         "episodes": 50})


def test_the_target_budget_is_where_every_pair_stands_as_at_the_end() -> None:
    curves = {"slide": curve(1.6, 300_000), "sac": curve(1.0, 100_000), "hrl": curve(0.0, 0)}
    settled, full = budget.settled_iteration(curves, "PushEnv-A", gap=0.2)
    assert {(s.a, s.b): s.sign for s in full} == {("hrl", "sac"): -1, ("hrl", "slide"): -1,
                                                 ("sac", "slide"): -1}
    # mean of the last 3 rounds: at 300k slide is (0 + 0 + 1.6) / 3 < sac, at 310k within the gap
    # of it (1.07 vs 1.0), from 320k ahead for good
    assert settled == 320_000


def test_an_early_lead_that_closes_is_no_order() -> None:
    late = curve(1.0, 600_000)
    early = curve(1.0, 50_000)
    settled, full = budget.settled_iteration({"a": early, "b": late}, "T", gap=0.2)
    assert [s.sign for s in full] == [0]
    assert settled == 620_000          # a stays ahead of b until b's last-3 mean is within the gap


def test_the_curves_cannot_choose_when_nothing_differs() -> None:
    flat = {("PushEnv-A", m): curve(0.0, 0) for m in ("slide", "sac")}
    with pytest.raises(budget.NoOrderingError, match="no pair of methods differs by 0.1"):
        budget.choose(flat, {"PushEnv-A": 2.0}, {}, PAPER)


def test_evaluation_episodes_make_each_gap_two_standard_errors_wide() -> None:
    curves = {("T", "a"): curve(0.6, 0, std=1.0), ("T", "b"): curve(0.0, 0, std=1.0)}
    (s,) = budget.standings({m: c for (_, m), c in curves.items()}, "T", 800_000, gap=0.1)
    # (2 x 1.96)^2 x (1 + 1) / (3 rounds x 0.6^2) = 28.5
    assert budget.eval_episodes(curves, [s], 800_000, most=50) == 29
    assert budget.eval_episodes(curves, [s], 800_000, most=20) == 20
    wide = {("T", "a"): curve(5.0, 0, std=1.0), ("T", "b"): curve(0.0, 0, std=1.0)}
    (s,) = budget.standings({m: c for (_, m), c in wide.items()}, "T", 800_000, gap=0.1)
    assert budget.eval_episodes(wide, [s], 800_000, most=50) == budget.MIN_EPISODES


def test_without_pretraining_curves_the_paper_pretraining_budget_stays() -> None:
    curves = {("PushEnv-A", "slide"): curve(1.6, 300_000), ("PushEnv-A", "sac"): curve(0.0, 0)}
    choice = budget.choose(curves, {"PushEnv-A": 2.0}, {}, PAPER)
    # against a flat 0, slide is ahead (by 1.6 / 3 > 0.2) from its first evaluation at 1.6
    assert choice.pretrain_iters == PAPER["pretrain_iters"] and choice.target_iters == 300_000


def pretrain_metrics(step_at: int, end: int = 500_000) -> pd.DataFrame:
    """Per-episode pre-training rows whose two statistics step from one level to another."""
    its = np.arange(20, end + 1, 20)
    up = (its >= step_at).astype(float)
    return pd.DataFrame({"phase": "pretrain", "iteration": its, "return": 0.0,
                         "generator/entropy": 12.0 - 9.0 * up,
                         "discriminator/heldout_accuracy": 0.02 + 0.1 * up})


def test_a_pretraining_statistic_settles_after_its_step_and_the_smoothing() -> None:
    settled = budget.pretrain_settled(pretrain_metrics(200_000))
    # bins of 5k; a trailing mean over 10 bins is within 20 % of the step 8 bins after it
    assert set(settled) == set(budget.PRETRAIN_STATS)
    for value in settled.values():
        assert 230_000 <= value <= 245_000
    noisy = pretrain_metrics(200_000).assign(**{"generator/entropy": lambda f: f["generator/entropy"]
                                                + np.random.default_rng(0).normal(0, 3, len(f))})
    assert budget.pretrain_settled(noisy)["generator/entropy"] < 300_000


def write_spotcheck(root: Path) -> Path:
    """A spot-check folder: SLIDE's pre-training and three complete target runs."""
    rows = [{"sweep": "spotcheck", "method": m, "task": "PushEnv-A", "variant": "default",
             "seed": 0, "iteration": int(it), "average_return": float(v), "std_return": 0.5,
             "status": "complete"}
            for m, c in {"slide": curve(1.6, 300_000), "sac": curve(1.0, 100_000),
                         "hrl": curve(0.0, 0)}.items()
            for it, v in zip(c["iteration"], c["average_return"], strict=True)]
    synthetic.write_tree(pd.DataFrame(rows), root, budget=PAPER)
    pre = root / "spotcheck" / "slide" / "PushEnv" / "default" / "seed0"
    pre.mkdir(parents=True)
    (pre / "config.yaml").write_text(yaml.safe_dump({
        "task": "PushEnv-A", "seed": 0, "pretrain_only": True, "budget": PAPER,
        "method": {"name": "slide", "n_skills": 4, "generator": "learned",
                   "generator_learner": {"hidden": 8, "target_entropy": 3.0}}}))
    (pre / "status.json").write_text(json.dumps({"state": "complete", "seconds": 9000}))
    (pre / "eval.csv").write_text("iteration,average_return,std_return,episodes\n")
    with (pre / "metrics.jsonl").open("w") as f:
        for row in pretrain_metrics(150_000).to_dict("records"):
            f.write(json.dumps(row) + "\n")
    synthetic.oracle_table({"PushEnv-A": 2.0}).reset_index().to_csv(root / "oracle.csv", index=False)
    return root / "spotcheck"


def test_the_command_writes_a_loadable_profile_and_its_evidence(tmp_path: Path) -> None:
    folder = write_spotcheck(tmp_path / "paper")
    out = tmp_path / "out"
    assert figures_main(["budget", "--spotcheck", str(folder), "--out", str(out)]) == 0
    report = json.loads((out / "lab-scale.json").read_text())
    assert report["choice"] == {"pretrain_iters": 190_000, "target_iters": 320_000,
                                "eval_every": 16_000, "eval_episodes": 10,
                                "checkpoint_every": 16_000}
    assert any("One seed" in line for line in report["summary"])
    profile = yaml.safe_load((out / "lab-scale.yaml").read_text())
    paper_profile = yaml.safe_load(Path("slidebench/conf/scale/paper.yaml").read_text())
    assert set(profile) == set(paper_profile)
    assert profile["scale"] == "lab" and profile["budget"] == report["choice"]


def test_unfinished_runs_stop_the_choice(tmp_path: Path) -> None:
    folder = write_spotcheck(tmp_path / "paper")
    status = folder / "sac" / "PushEnv-A" / "default" / "seed0" / "status.json"
    status.write_text(json.dumps({"state": "running"}))
    assert figures_main(["budget", "--spotcheck", str(folder), "--out", str(tmp_path / "o")]) == 1
    assert not (tmp_path / "o").exists()


def test_a_spot_check_without_target_runs_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = write_spotcheck(tmp_path / "paper")
    for method in ("slide", "sac", "hrl"):       # only the pre-training is left
        shutil.rmtree(folder / method / "PushEnv-A")
    assert figures_main(["budget", "--spotcheck", str(folder), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "no task has two complete target runs: the curves" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_the_report_states_the_choice_its_validation_and_each_sweeps_cost(tmp_path: Path) -> None:
    folder = write_spotcheck(tmp_path / "paper")
    lab = tmp_path / "lab"
    # a lab run of SAC, 10 episodes a round: at 1.0 from 100k, as its paper-budget run at 320k
    sac = curve(1.0, 100_000).query("iteration <= 320_000")
    curves, metrics, paper = budget.read_spotcheck(folder)
    chosen = budget.choose(curves, {"PushEnv-A": 2.0}, metrics, paper).profile()
    synthetic.write_tree(sac.assign(sweep="spotcheck", method="sac", task="PushEnv-A",
                                    variant="default", seed=0, status="complete"),
                         lab, seconds=320.0, budget=chosen)
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    (sweeps / "comparison.yaml").write_text(yaml.safe_dump(
        {"description": "two seeds of three methods", "methods": ["slide", "sac", "hrl"],
         "tasks": ["PushEnv-A"], "seeds": [0, 1]}))
    profile = tmp_path / "lab.yaml"
    text = "\n".join(budget.report_lines(folder, {"PushEnv-A": 2.0}, lab_root=lab,
                                         profile=profile, sweeps_dir=sweeps))
    assert "chooses pretrain_iters 190,000, target_iters 320,000" in text
    assert f"`{profile.as_posix()}` does not exist yet" in text
    assert "sac on PushEnv-A at scale=lab: final return 1.000 against 1.000" in text
    assert "stands as at the paper's budget against hrl, slide" in text
    # 2 seeds x (slide's 190k pre-training at 9000 s / 500k + 320k target iterations of each of
    # three methods: hrl and slide at 60 s / 800k, sac at its lab run's 320 s / 320k)
    per_seed = 190_000 * 9000 / 500_000 + 2 * 320_000 * 60 / 800_000 + 320
    (row,) = [line for line in text.splitlines() if line.startswith("| comparison |")]
    assert row.split(" | ")[1:3] == ["8", f"{2 * per_seed / 3600:.1f}"]
    profile.write_text(yaml.safe_dump({"budget": {**PAPER, "target_iters": 10_000}}))
    again = "\n".join(budget.report_lines(folder, {"PushEnv-A": 2.0}, lab_root=lab,
                                          profile=profile, sweeps_dir=sweeps))
    assert "not this choice: copy" in again


def test_a_lab_run_at_another_profile_does_not_validate_the_choice(tmp_path: Path) -> None:
    folder = write_spotcheck(tmp_path / "paper")
    lab = tmp_path / "lab"
    earlier = {**PAPER, "target_iters": 50_000, "eval_every": 2000, "eval_episodes": 10}
    sac = curve(1.0, 0).query("iteration <= 50_000")
    synthetic.write_tree(sac.assign(sweep="spotcheck", method="sac", task="PushEnv-A",
                                    variant="default", seed=0, status="complete"),
                         lab, budget=earlier)
    text = "\n".join(budget.report_lines(folder, {"PushEnv-A": 2.0}, lab_root=lab,
                                         profile=tmp_path / "lab.yaml", sweeps_dir=tmp_path))
    assert "No complete target run at scale=lab" in text and "final return" not in text
    assert ("sac on PushEnv-A at scale=lab was made at another profile (pretrain_iters 500000 "
            "there, 190000 chosen; target_iters 50000 there, 320000 chosen;") in text


def test_the_report_says_why_no_scale_is_chosen_yet(tmp_path: Path) -> None:
    folder = write_spotcheck(tmp_path / "paper")
    (folder / "sac" / "PushEnv-A" / "default" / "seed0" / "status.json").write_text(
        json.dumps({"state": "running"}))
    profile = tmp_path / "lab.yaml"
    (line,) = budget.report_lines(folder, {"PushEnv-A": 2.0}, lab_root=tmp_path / "lab",
                                  profile=profile)
    assert line.startswith("Not chosen yet:") and "sac on PushEnv-A (running)" in line
    profile.write_text(yaml.safe_dump({"budget": {**PAPER, "target_iters": 10_000}}))
    first, _, kept = budget.report_lines(folder, {"PushEnv-A": 2.0}, lab_root=tmp_path / "lab",
                                         profile=profile)
    assert first == line and "'target_iters': 10000" in kept and "stands until" in kept



@pytest.mark.parametrize(("target", "every"), [(50_000, 2000), (320_000, 16_000), (10_000, 1000),
                                               (130_000, 5000)])
def test_the_lab_evaluation_period_divides_the_target_budget(target: int, every: int) -> None:
    assert budget.eval_period(target) == every
    assert target % every == 0 and target // every >= min(budget.EVAL_ROUNDS, target // 1000)
