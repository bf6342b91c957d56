"""A sweep's projected wall time: jobs priced by measured runs, scheduled as the launcher does."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import synthetic_results as synthetic
import yaml

from slidebench.sweep import projection
from slidebench.sweep.__main__ import main as sweep_main
from slidebench.sweep.plan import PlannedRun


def job(kind: str, method: str, task: str, iterations: int, needs: PlannedRun | None = None
        ) -> PlannedRun:
    budget = {"pretrain_iters": iterations, "target_iters": iterations}
    return PlannedRun(kind, method, task, "default", 0, {"budget": budget, "run_dir": "x"},
                      needs=needs)


def test_targets_wait_for_their_pretraining_and_for_a_free_slot() -> None:
    push, tidy = job("pretrain", "slide", "PushEnv", 100), job("pretrain", "slide", "TidyEnv", 100)
    runs = [job("run", "slide", t, 50, needs=push if t.startswith("Push") else tidy)
            for t in ("PushEnv-A", "PushEnv-B", "TidyEnv-A", "TidyEnv-B")]
    plan = [push, tidy, *runs]
    seconds = [float(r.total) for r in plan]
    assert projection.makespan(plan, seconds, 1) == 400
    assert projection.makespan(plan, seconds, 2) == 200      # both pre-trainings, then 2 x 2 runs
    assert projection.makespan(plan, seconds, 64) == 150     # the longest chain
    with pytest.raises(ValueError, match="slots must be at least 1"):
        projection.makespan(plan, seconds, 0)


def write_runs(root: Path) -> None:
    rows = [{"sweep": "s", "method": m, "task": "PushEnv-B", "variant": "default", "seed": 0,
             "iteration": 100, "average_return": 0.0, "std_return": 0.0, "status": "complete"}
            for m in ("slide", "sac")]
    synthetic.write_tree(pd.DataFrame(rows), root, seconds=400.0,
                         budget={"pretrain_iters": 100, "target_iters": 200, "eval_every": 100,
                                 "eval_episodes": 2, "checkpoint_every": 100})
    pre = root / "s" / "slide" / "PushEnv" / "default" / "seed0"
    pre.mkdir(parents=True)
    (pre / "config.yaml").write_text(yaml.safe_dump({
        "task": "PushEnv-B", "pretrain_only": True, "method": {"name": "slide"},
        "budget": {"pretrain_iters": 100, "target_iters": 200}}))
    (pre / "status.json").write_text(json.dumps({"state": "complete", "seconds": 300.0}))
    (pre / "eval.csv").write_text("iteration,average_return,std_return,episodes\n")


def test_costs_are_measured_per_method_and_kind_and_the_rest_assumed(tmp_path: Path) -> None:
    write_runs(tmp_path)
    rates = projection.measured_rates(tmp_path)
    assert rates == {("slide", "run"): 2.0, ("sac", "run"): 2.0, ("slide", "pretrain"): 3.0}
    plan = [job("pretrain", "uniform", "PushEnv", 10), job("run", "hrl", "PushEnv-A", 10)]
    priced = projection.price(plan, rates)
    assert priced.seconds == [30.0, 20.0] and priced.assumed == [("uniform", "pretrain"), ("hrl", "run")]
    with pytest.raises(ValueError, match="no complete run run measured"):
        projection.price(plan, {("slide", "pretrain"): 3.0})


def test_the_dry_run_prints_the_projection(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_runs(tmp_path / "measured")
    sweep = tmp_path / "two.yaml"
    sweep.write_text(yaml.safe_dump({"methods": ["slide", "sac"], "tasks": ["PushEnv-B"],
                                     "seeds": [0], "defaults": {"scale": "smoke"}}))
    assert sweep_main([str(sweep), "--dry-run", "--rates", str(tmp_path / "measured"),
                       "--slots", "1", "--slots", "2", f"results_dir={tmp_path / 'r'}"]) == 0
    out = capsys.readouterr().out
    # smoke budget: slide pre-trains 200 x 3 s, then its 200-iteration run at 2 s; SAC runs beside
    assert "priced by 3 measured (method, kind) costs" in out
    assert "on 1 slots: 0.4 h" in out and "on 2 slots: 0.3 h" in out


def test_rates_from_a_sweep_folder_names_the_results_root(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_runs(tmp_path / "measured")
    sweep = tmp_path / "two.yaml"
    sweep.write_text(yaml.safe_dump({"methods": ["sac"], "tasks": ["PushEnv-B"], "seeds": [0],
                                     "defaults": {"scale": "smoke"}}))
    sweep_folder = tmp_path / "measured" / "s"
    assert sweep_main([str(sweep), "--dry-run", "--rates", str(sweep_folder),
                       f"results_dir={tmp_path / 'r'}"]) == 2
    err = capsys.readouterr().err
    assert "no run directory under it" in err and f"try its parent {tmp_path / 'measured'}" in err
