"""slidebench.results: the long frame the figures read, run tables, half-written rows, run locks."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

from slidebench import results

HEADER = "iteration,average_return,std_return,episodes\n"


def make_run(root: Path, sweep: str, method: str, task: str, variant: str, seed: int,
             rows: list[tuple[int, float]], state: str | None = "complete", tail: str = "",
             **status: object) -> Path:
    path = root / sweep / method / task / variant / f"seed{seed}"
    path.mkdir(parents=True)
    body = "".join(f"{i},{r},{r / 10},2\n" for i, r in rows)
    (path / "eval.csv").write_text(HEADER + body + tail)
    if state is not None:
        (path / "status.json").write_text(json.dumps({"state": state, **status}))
    return path


def test_load_is_long_form_with_the_contract_columns(tmp_path: Path) -> None:
    make_run(tmp_path, "comparison", "slide", "PushEnv-A", "default", 0, [(0, 1.0), (100, 2.5)])
    make_run(tmp_path, "comparison", "slide", "PushEnv-A", "default", 1, [(0, 0.5)], state="running")
    make_run(tmp_path, "ablation_skills", "slide", "PushEnv-A", "K4", 0, [(0, 3.0)])
    make_run(tmp_path, "ablation_skills", "slide", "PushEnv", "K4", 0, [])       # pre-training job
    frame = results.load(tmp_path)
    assert list(frame.columns) == list(results.RESULT_COLUMNS)
    assert len(frame) == 4
    assert frame.seed.dtype == "int64" and frame.iteration.dtype == "int64"
    assert frame.average_return.dtype == "float64"
    first = frame[(frame.sweep == "comparison") & (frame.seed == 0)]
    assert list(first.iteration) == [0, 100] and list(first.average_return) == [1.0, 2.5]
    assert list(first.std_return) == [0.1, 0.25] and set(first.status) == {"complete"}
    assert set(frame[frame.seed == 1].status) == {"running"}
    assert "PushEnv" not in set(frame.task)
    only = results.load(tmp_path, sweep="ablation_skills")
    assert set(only.variant) == {"K4"} and len(only) == 1


def test_a_half_written_row_is_left_out(tmp_path: Path) -> None:
    make_run(tmp_path, "s", "m", "PushEnv-A", "default", 0, [(0, 1.0), (10, 2.0)], state="running",
             tail="20,3.")                                  # a crash mid-append
    frame = results.load(tmp_path)
    assert list(frame.iteration) == [0, 10]


def test_empty_and_missing_roots_give_empty_frames(tmp_path: Path) -> None:
    for root in (tmp_path, tmp_path / "absent"):
        frame = results.load(root)
        assert frame.empty and list(frame.columns) == list(results.RESULT_COLUMNS)
        assert results.runs(root).empty


def test_runs_table_status_and_errors(tmp_path: Path) -> None:
    make_run(tmp_path, "s", "m", "PushEnv-A", "default", 0, [(0, 1.0), (10, 4.0)])
    make_run(tmp_path, "s", "m", "PushEnv-B", "default", 0, [(0, 1.0)], state="failed",
             error="RuntimeError: boom")
    make_run(tmp_path, "s", "m", "PushEnv-C", "default", 0, [], state=None)
    table = results.runs(tmp_path).set_index("task")
    assert list(table.columns) == [c for c in results.RUN_COLUMNS if c != "task"]
    assert table.loc["PushEnv-A", "status"] == "complete"
    assert table.loc["PushEnv-A", "final_return"] == 4.0 and table.loc["PushEnv-A", "last_iteration"] == 10
    assert table.loc["PushEnv-B", "error"] == "RuntimeError: boom"
    assert table.loc["PushEnv-C", "status"] == "pending" and table.loc["PushEnv-C", "evaluations"] == 0


def test_layout_ignores_other_folders(tmp_path: Path) -> None:
    make_run(tmp_path, "s", "m", "PushEnv-A", "default", 0, [(0, 1.0)])
    (tmp_path / "s" / ".submitit" / "123" / "x" / "seed0").mkdir(parents=True)   # job files
    (tmp_path / "runs" / "slide" / "PushEnv-A" / "seed0").mkdir(parents=True)    # single runs
    (tmp_path / "s" / "m" / "PushEnv-A" / "default" / "seedling").mkdir()
    assert [key.task for key, _ in results.run_dirs(tmp_path)] == ["PushEnv-A"]


def test_corrupt_status_reads_as_pending(tmp_path: Path) -> None:
    path = make_run(tmp_path, "s", "m", "PushEnv-A", "default", 0, [(0, 1.0)])
    (path / "status.json").write_text('{"state": "compl')
    assert results.status(path) == "pending"


def _holder(path: Path, seconds: float) -> subprocess.Popen:
    """Another process holding the run directory's lock (a plain flock on its lock file)."""
    code = ("import fcntl, os, sys, time\n"
            "os.makedirs(sys.argv[1], exist_ok=True)\n"
            "fd = os.open(os.path.join(sys.argv[1], '.lock'), os.O_RDWR | os.O_CREAT)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(float(sys.argv[2]))")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path), str(seconds)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
    return proc


def test_run_lock_excludes_a_second_writer_and_dies_with_its_holder(tmp_path: Path) -> None:
    path = tmp_path / "run"
    assert results.LOCK_NAME == ".lock" and not results.is_locked(path)
    holder = _holder(path, 2.0)
    assert results.is_locked(path)
    started = time.time()
    with results.run_lock(path):                 # waits for the holder to let go
        assert time.time() - started > 1.0
    assert holder.wait() == 0
    killed = _holder(path, 60.0)
    killed.kill()                                # kill -9: the kernel drops the flock
    killed.wait()
    assert not results.is_locked(path)


@pytest.mark.parametrize("text, expected", [("", []), ("a\n", ["a"]), ("a\nb", ["a"]),
                                            ("a\n\nb\n", ["a", "b"])])
def test_complete_lines(tmp_path: Path, text: str, expected: list[str]) -> None:
    (tmp_path / "f").write_text(text)
    assert results.complete_lines(tmp_path / "f") == expected


def test_read_eval_types(tmp_path: Path) -> None:
    path = make_run(tmp_path, "s", "m", "PushEnv-A", "default", 0, [(0, 1.0)])
    frame = results.read_eval(path)
    assert isinstance(frame, pd.DataFrame) and frame.episodes.dtype == "int64"
    assert results.read_eval(tmp_path / "nothing").empty


def test_a_runs_metrics_are_read_plain_or_from_their_gzip_archive(tmp_path: Path) -> None:
    assert results.metrics_file(tmp_path) is None
    text = '{"phase": "pretrain", "iteration": 20}\n'
    with gzip.open(tmp_path / results.METRICS_ARCHIVE, "wt") as f:
        f.write(text)
    assert results.read_text(results.metrics_file(tmp_path)) == text
    (tmp_path / "metrics.jsonl").write_text(text + text)       # a live file wins over an archive
    assert results.read_text(results.metrics_file(tmp_path)) == text + text


def test_reading_results_loads_neither_mujoco_nor_torch() -> None:
    """The figures and the sweep's status tables import this module on machines (a laptop, a login
    node) where loading the simulator and torch would be seconds for nothing."""
    code = ("import sys, slidebench.results\n"
            "print(sorted(m for m in ('mujoco', 'dm_control', 'torch') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


@pytest.mark.parametrize("key", sorted(results.INTRODUCED))
def test_a_run_made_before_a_key_existed_is_the_run_planned_with_its_neutral_value(
        tmp_path: Path, key: str) -> None:
    """Adding a config key must not orphan the runs already in results/ (session 15's
    `method.partition_bins` made the committed pre-trainings unresumable); another value is
    still another run."""
    *sections, name = key.split(".")

    def config(**leaf: Any) -> dict[str, Any]:
        tree: dict[str, Any] = {"other": 1, **leaf}
        for section in reversed(sections):
            tree = {section: tree}
        return {"seed": 0, **tree}

    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config()))
    assert results.config_differences(tmp_path, config(**{name: results.INTRODUCED[key]})) == []
    assert results.config_differences(tmp_path, config(**{name: "something else"})) == [
        f"{key}: '<unset>' on disk, 'something else' now"]


def test_a_pre_training_is_the_same_run_whatever_pi_h_is(tmp_path: Path) -> None:
    """The skills of a pre-training-only run do not depend on the target stage's DQN, so a change
    to it keeps the pre-training; a target run under another DQN is another run."""
    def config(pretrain_only: bool, period: int) -> dict[str, Any]:
        return {"seed": 0, "pretrain_only": pretrain_only,
                "method": {"n_skills": 4, "dqn": {"target_period": period}}}

    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config(True, 2000)))
    assert results.config_differences(tmp_path, config(True, 500)) == []
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config(False, 2000)))
    assert results.config_differences(tmp_path, config(False, 500)) == [
        "method.dqn.target_period: 2000 on disk, 500 now"]
    stored = config(True, 2000)
    stored["method"]["n_skills"] = 8                 # the skills' own keys still make the run
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(stored))
    assert results.config_differences(tmp_path, config(True, 500)) == [
        "method.n_skills: 8 on disk, 4 now"]
