"""`python -m slidebench.figures feasibility`: how often pre-training runs' skills earn reward."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from pretraining_runs import tiny_run

from slidebench.figures import __main__ as cli
from slidebench.figures import feasibility
from slidebench.figures.pretraining import PretrainingRun


def synthetic(generator: str, returns: list[float]) -> PretrainingRun:
    """A run whose episodes end every 20 iterations with these returns."""
    metrics = pd.DataFrame({"iteration": [20 * (i + 1) for i in range(len(returns))],
                            "return": returns})
    return PretrainingRun(Path("x"), "PushEnv", "slide", generator, 4, 64, 1.0, 20 * len(returns),
                          metrics)


def test_bins_count_rewarded_and_positive_episodes() -> None:
    # bins of 40 iterations: (0, 40] holds episodes ending at 20 and 40, (40, 80] at 60 and 80
    run = synthetic("learned", [0.0, 0.5, -0.2, 1e-9, 0.3])
    got = feasibility.trend(run, 40)
    assert got["iteration"].tolist() == [40, 80, 120]
    assert got["episodes"].tolist() == [2, 2, 1]
    assert got["rewarded"].tolist() == [0.5, 0.5, 1.0]      # 1e-9 is below REWARDED: untouched
    assert got["positive"].tolist() == [0.5, 0.0, 1.0]
    assert got["return"].tolist() == pytest.approx([0.25, -0.1, 0.3])
    both = feasibility.trends([run, synthetic("partition", [0.1] * 4)], 40)
    lines = feasibility.table_lines(both, "PushEnv", upto=80)
    assert lines[0] == "| run | measure | ≤ 0.04k | ≤ 0.08k |"
    assert "| SLIDE (ours): learned g | episodes with a positive return | 50.0% | 0.0% |" in lines
    assert "| SLIDE (ours): a fixed mode of W per skill | mean episode return | +0.1000 | +0.1000 |" \
        in lines


def test_the_command_draws_each_family_and_writes_its_numbers(tmp_path: Path,
                                                              run_config: Any) -> None:
    runs = [tiny_run(run_config, tmp_path / m, m) for m in ("slide", "uniform")]
    out = tmp_path / "out"
    assert cli.main(["feasibility", *map(str, runs), "--out", str(out), "--bin", "100"]) == 0
    for suffix in ("png", "pdf"):
        assert (out / f"feasibility-PushEnv.{suffix}").stat().st_size > 0
    rows = json.loads((out / "feasibility-PushEnv.json").read_text())
    assert {r["run"] for r in rows} == {"SLIDE (ours): learned g", "Uniform: Uniform(W)"}
    assert [r["iteration"] for r in rows if r["run"].startswith("Uniform")] == [100, 200]
    assert cli.main(["feasibility", str(runs[0]), "--bin", "0"]) == 2
    assert cli.main(["feasibility", str(tmp_path)]) == 2          # not a run directory
