"""The sweep runner: sweep files, bad input, pre-training reuse, failures, kill -9 and resume.

Most tests use two small example adapters registered here (one pre-trains, one does not), so the
runner is tested on its own at a tiny budget; the sweep files themselves are checked for their
grids, and one test runs real SLIDE through `python -m slidebench.sweep`. Worker processes
(launcher=local, the kill tests) import this module to get the examples registered: it is on
PYTHONPATH for them and its name is in each job's `imports`.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml
from example_method import ExampleRandom
from hydra.core.config_store import ConfigStore

from slidebench import methods, results
from slidebench.core import EnvInfo, Episode, Phase
from slidebench.methods.schema import MethodConfig
from slidebench.sweep import launch, load_sweep
from slidebench.sweep.__main__ import main, prepare
from slidebench.sweep.spec import SweepError, sweeps_dir

TESTS = Path(__file__).resolve().parent
ALL_METHODS = ["slide", "sac", "hrl", "diayn", "dads", "uniform"]
TARGETS = ["PushEnv-A", "PushEnv-B", "PushEnv-C", "TidyEnv-A", "TidyEnv-B", "TidyEnv-C"]
TINY = ["budget.pretrain_iters=20", "budget.target_iters=20", "budget.eval_every=20",
        "budget.eval_episodes=1", "budget.checkpoint_every=20"]


@dataclass(frozen=True)
class ExampleConfig(MethodConfig):
    """The example methods' keys (their config nodes below)."""

    scale_actions: float = 1.0
    fail: bool = False


class ExampleFlat(ExampleRandom):
    """No pre-training: uniform random actions (the README's example), scaled, optionally failing."""

    config = ExampleConfig

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"):
        if cfg.get("scale_actions", 1.0) <= 0:
            raise ValueError(f"method.scale_actions: got {cfg['scale_actions']}, expected > 0")
        super().__init__(info, cfg, seed, device)
        self.scale = float(cfg.get("scale_actions", 1.0))
        self.fail = bool(cfg.get("fail", False))

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        if self.fail and phase == "target" and explore:
            raise RuntimeError("example failure on purpose")
        return self.scale * super().act(obs, phase, explore)

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        return {}


class ExampleSkills(ExampleFlat):
    """Pre-trains: a 'skill' (an action bias) learned from pre-training rewards steers the target
    stage, so a target run's curve depends on which skills.pt it loaded."""

    pretrains = True

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"):
        super().__init__(info, cfg, seed, device)
        self.learned = 0.0

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        action = super().act(obs, phase, explore)
        bias = np.tanh(self.learned) * 0.5 * (self.info.action_high - self.info.action_low)
        return np.clip(0.5 * action + bias, self.info.action_low, self.info.action_high)

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        if phase == "pretrain":
            self.learned += float(episode.rewards.sum()) + float(self.rng.normal())
        return {"learned": self.learned}

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "learned": self.learned}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        super().load_state_dict(state)
        self.learned = state["learned"]

    def skills_state_dict(self) -> dict[str, Any]:
        return {"learned": self.learned}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        self.learned = float(state["learned"])


methods.register("example-flat")(ExampleFlat)
methods.register("example-skills")(ExampleSkills)
for _name in ("example-flat", "example-skills"):
    ConfigStore.instance().store(group="method", name=_name,
                                 node={"name": _name, "scale_actions": 1.0, "fail": False})


def write_sweep(folder: Path, name: str = "mini", **fields: Any) -> Path:
    """A sweep file over the example methods (fields override the defaults)."""
    spec: dict[str, Any] = {"methods": ["example-skills", "example-flat"],
                            "tasks": ["PushEnv-A", "TidyEnv-B"], "seeds": [0], "overrides": TINY,
                            "defaults": {"scale": "smoke", "launcher": "debug"}}
    spec.update(fields)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def curves(root: Path) -> dict[str, str]:
    """eval.csv of every run directory under root, by its place in the layout."""
    return {str(p.relative_to(root)): (p / "eval.csv").read_text()
            for _, p in results.run_dirs(root)}


# --- the sweep files -------------------------------------------------------------------------

def _load_file(name: str, *args: str):
    return load_sweep(sweeps_dir() / name, args, methods=ALL_METHODS, tasks=TARGETS,
                      scales=["mini", "paper", "smoke"])


def test_comparison_grid_is_every_method_task_and_five_seeds() -> None:
    sweep = _load_file("comparison.yaml")
    assert sweep.methods == tuple(ALL_METHODS)
    assert sweep.tasks == tuple(TARGETS)
    assert sweep.seeds == (0, 1, 2, 3, 4)
    assert list(sweep.variants) == ["default"]
    assert (sweep.scale, sweep.launcher) == ("paper", "local")
    small = _load_file("comparison.yaml", "scale=smoke", "seeds=[0]", "launcher=debug")
    assert (small.scale, small.seeds, small.launcher) == ("smoke", (0,), "debug")


@pytest.mark.parametrize("name, variants, key", [
    ("ablation_skills.yaml", {"K1": "1", "K4": "4", "K16": "16", "K64": "64", "K256": "256"},
     "method.n_skills"),
    ("ablation_entropy.yaml", {f"H{h}": f"{h}.0" for h in range(1, 6)},
     "method.generator_learner.target_entropy"),
])
def test_ablation_axes(name: str, variants: dict[str, str], key: str) -> None:
    sweep = _load_file(name)
    assert (sweep.methods, sweep.tasks, len(sweep.seeds)) == (("slide",), ("PushEnv-A",), 5)
    assert {v: ov for v, ov in sweep.variants.items()} == {v: (f"{key}={x}",) for v, x in variants.items()}


def test_ablation_terms_drops_each_term_once() -> None:
    sweep = _load_file("ablation_terms.yaml")
    assert sweep.variants["full"] == ()
    dropped = {ov for v, ovs in sweep.variants.items() if v != "full" for ov in ovs}
    assert dropped == {f"method.generator_learner.use_{t}=false"
                       for t in ("inter_skill_diversity", "intra_skill_diversity", "feasibility")}


def test_axes_multiply_and_cli_selects(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, axes={"a": {"x": ["budget.eval_every=10"], "y": []},
                                       "b": {"p": [], "q": ["budget.eval_episodes=2"]}})
    sweep = load_sweep(path, ["variants=[x-q]"], methods=["example-flat", "example-skills"],
                       tasks=TARGETS, scales=["smoke"])
    assert list(sweep.variants) == ["x-q"]
    assert sweep.variants["x-q"] == ("budget.eval_every=10", "budget.eval_episodes=2")


# --- bad input: one clear error, nothing run -------------------------------------------------

BAD_CLI = [
    (["methods=[slidee]"], "unknown method 'slidee'; valid: .*example-flat"),
    (["methods=[]"], "methods: expected a non-empty list"),
    (["tasks=[PushEnv-Z]"], "unknown target task 'PushEnv-Z'; valid: PushEnv-A"),
    (["tasks=[PushEnv]"], "unknown target task 'PushEnv'"),
    (["seeds=[-1]"], "seeds: expected a non-empty list of non-negative integers"),
    (["seeds=[0,0]"], "seeds repeated"),
    (["seeds=[a]"], "seeds: expected"),
    (["seeds=[true]"], "seeds: expected"),
    (["scale=huge"], "unknown scale 'huge'; valid: lab, mini, paper, smoke"),
    (["launcher=kubernetes"], "unknown launcher 'kubernetes'; valid: local, slurm, debug"),
    (["variants=[K7]"], "unknown variant 'K7'; valid: default"),
    (["local.max_parallel=many"], "local.max_parallel: got 'many', expected an integer"),
    (["local.nope=1"], "local: unknown key"),
    (["slurm.partion=gpu"], "slurm: unknown key.*'partion'.*allowed: partition"),
    (["slurm.mem_gb=-4"], "slurm.mem_gb: got -4"),
    (["local.timeout_min=0"], "local.timeout_min: got 0, expected at least 1"),
    (["slurm.cpus_per_task=0"], "slurm.cpus_per_task: got 0, expected at least 1"),
    (["slurm.array_parallelism=0"], "slurm.array_parallelism: got 0"),
    (["slurm.timeout_min=1"], "slurm.signal_delay_s: got 120, expected less than the time limit"),
    (["slurm=gpu"], "slurm: set one field"),
    (["slurm.additional_parameters=[qos]"], "slurm.additional_parameters: expected a mapping"),
    (["seed=3"], "'seed' is set by the sweep itself.*seeds="),
    (["task=PushEnv-B"], "'task' is set by the sweep itself.*tasks="),
    (["run_dir=/tmp/x"], "'run_dir' is set by the sweep itself.*results_dir="),
    (["justaword"], "expected key=value"),
    (["lancher=local"], "override 'lancher=local' is not valid.*lancher.*sweep keys: methods"),
    (["budget.target_iters=lots"], "budget.target_iters: got 'lots', expected an integer"),
    (["budget.target_iters=0"], "budget.target_iters: got 0"),
    (["device=tpu"], "device: got 'tpu'"),
    (["budget=5"], "budget: got 5, expected a mapping with keys pretrain_iters"),
    (["threads=0"], "threads: got 0"),
    (["record=maybe"], "record: got 'maybe'"),
    (["method.scale_actions=-1"], "method 'example-\\w+', variant 'default': .*scale_actions"),
    (["budget.eval_episodes=2", "local.max_parallel=1"], ""),   # valid: must not error
]


@pytest.mark.parametrize("words, message", BAD_CLI)
def test_bad_command_line_fails_before_anything_runs(tmp_path: Path, words: list[str],
                                                      message: str) -> None:
    path = write_sweep(tmp_path)
    if not message:
        prepare(str(path), [f"results_dir={tmp_path / 'out'}", *words])
        return
    with pytest.raises(SweepError, match=message):
        prepare(str(path), [f"results_dir={tmp_path / 'out'}", *words])
    assert not (tmp_path / "out").exists()


BAD_FILES = [
    ({"metods": ["slide"]}, r"unknown key\(s\) 'metods'; allowed: description, methods"),
    ({"defaults": {"scale": "smoke", "lancher": "debug"}}, r"defaults: unknown key\(s\) 'lancher'"),
    ({"defaults": "smoke"}, "defaults: expected a mapping"),
    ({"tasks": "TidyEnv-Q"}, "unknown target task 'TidyEnv-Q'"),
    ({"seeds": None}, "the grid needs seeds"),
    ({"axes": {"k": {"bad name": []}}}, "variant name 'bad name'"),
    ({"axes": {"k": {"..": []}}}, "variant name '..'.*not starting with '.'"),
    ({"axes": {"k": {".hidden": []}}}, "variant name '.hidden'"),
    ({"axes": {"k": {}}}, "axes.k: expected a non-empty mapping"),
    ({"axes": {"k": {"x": ["method.n_skills"]}}}, "expected a run-config override 'key=value'"),
    ({"axes": {"k": {"x": ["method=slide"]}}}, "'method' is set by the sweep itself"),
    ({"axes": {"k": {"x": ["method.not_a_key=3"]}}}, "variant 'x': override 'method.not_a_key=3'"),
    ({"overrides": "budget.target_iters=10"}, "overrides: expected a list"),
    ({"overrides": ["budget.eval_episodes=0"]}, "budget.eval_episodes: got 0"),
    ({"methods": ["example-flat", "example-flat"]}, "names repeated"),
]


@pytest.mark.parametrize("fields, message", BAD_FILES)
def test_bad_sweep_file_fails_before_anything_runs(tmp_path: Path, fields: dict[str, Any],
                                                   message: str) -> None:
    path = write_sweep(tmp_path, **fields)
    assert main([str(path), f"results_dir={tmp_path / 'out'}"]) == 2
    with pytest.raises(SweepError, match=message):
        prepare(str(path), [f"results_dir={tmp_path / 'out'}"])
    assert not (tmp_path / "out").exists()


def test_missing_file_and_unparsable_yaml(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main([str(tmp_path / "nope.yaml")]) == 2
    assert "not found; the sweeps: sweeps/ablation_entropy.yaml" in capsys.readouterr().err
    (tmp_path / "broken.yaml").write_text("methods: [slide\n")
    with pytest.raises(SweepError, match="not valid YAML"):
        prepare(str(tmp_path / "broken.yaml"), [])
    # plain YAML keeps the last of a repeated key, silently: here it is an error naming the key
    (tmp_path / "twice.yaml").write_text("methods: [slide]\ntasks: [PushEnv-A]\nseeds: [0]\n"
                                         "seeds: [1, 2]\n")
    with pytest.raises(SweepError, match="not valid YAML.*key 'seeds' given twice"):
        prepare(str(tmp_path / "twice.yaml"), [])


def test_method_without_config_is_named(tmp_path: Path) -> None:
    methods.register("example-noconf")(ExampleFlat)
    with pytest.raises(SweepError, match="'example-noconf' is registered but has no config"):
        prepare(str(write_sweep(tmp_path, methods=["example-noconf"])), [])


def test_slurm_without_sbatch_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    sweep, plan = prepare(str(write_sweep(tmp_path)), ["launcher=slurm", f"results_dir={tmp_path}"])
    with pytest.raises(SweepError, match="sbatch is not on PATH"):
        launch.execute(sweep, plan)


# --- running ---------------------------------------------------------------------------------

def test_dry_run_prints_the_table_and_runs_nothing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = write_sweep(tmp_path, seeds=[0, 1])
    out = tmp_path / "out"
    assert main([str(path), f"results_dir={out}", "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "4 pre-training jobs shared by 4 target runs" in text
    assert "12 jobs: 12 pending" in text
    assert not out.exists()


@pytest.mark.slow
def test_debug_sweep_layout_reuse_load_and_skip(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = write_sweep(tmp_path, seeds=[0, 1])
    out = tmp_path / "out"
    assert main([str(path), f"results_dir={out}"]) == 0
    root = out / "smoke" / "mini"
    for seed in (0, 1):
        for family, task in (("PushEnv", "PushEnv-A"), ("TidyEnv", "TidyEnv-B")):
            pre = root / "example-skills" / family / "default" / f"seed{seed}"
            assert results.status(pre) == "complete" and (pre / "skills.pt").is_file()
            assert results.read_eval(pre).empty            # pre-training jobs log no evaluations
            target = root / "example-skills" / task / "default" / f"seed{seed}"
            assert yaml.safe_load((target / "config.yaml").read_text())["pretrained"] == \
                str(pre / "skills.pt")
            phases = {json.loads(line)["phase"] for line in (target / "metrics.jsonl").open()}
            assert phases == {"target"}                     # it did not pre-train again
            flat = root / "example-flat" / task / "default" / f"seed{seed}"
            assert results.status(flat) == "complete"
    frame = results.load(out / "smoke")
    assert list(frame.columns) == list(results.RESULT_COLUMNS)
    assert len(frame) == 2 * 2 * 2 * 2                      # methods x tasks x seeds x evaluations
    assert set(frame.status) == {"complete"} and set(frame.iteration) == {0, 20}
    assert set(frame.variant) == {"default"} and set(frame.sweep) == {"mini"}
    for _, group in frame.groupby(["method", "task", "seed"]):
        assert list(group.iteration) == [0, 20]
    before = {p: (p / "eval.csv").stat().st_mtime_ns for _, p in results.run_dirs(out / "smoke")}
    capsys.readouterr()
    assert main([str(path), f"results_dir={out}"]) == 0
    assert "12 of 12 jobs already complete: skipped" in capsys.readouterr().out
    assert before == {p: (p / "eval.csv").stat().st_mtime_ns for _, p in results.run_dirs(out / "smoke")}
    assert main([str(path), f"results_dir={out}", "--dry-run"]) == 0
    assert "12 jobs: 12 complete" in capsys.readouterr().out
    # results/ in git keeps a pre-training job's status.json but not its skills.pt: while every
    # run that starts from it is complete it is not needed; once one is not, it is redone (the
    # same bits: its seed and config are the same) before that run.
    pre = root / "example-skills" / "PushEnv" / "default" / "seed0"
    skills = (pre / "skills.pt").read_bytes()
    (pre / "skills.pt").unlink()
    (pre / "checkpoint.pt").unlink()
    assert main([str(path), f"results_dir={out}", "--dry-run"]) == 0
    assert "12 jobs: 11 complete, 1 not needed" in capsys.readouterr().out
    assert main([str(path), f"results_dir={out}"]) == 0
    assert not (pre / "skills.pt").exists()
    (root / "example-skills" / "PushEnv-A" / "default" / "seed0" / "status.json").unlink()
    assert main([str(path), f"results_dir={out}", "--dry-run"]) == 0
    assert "12 jobs: 10 complete, 1 pending, 1 partial" in capsys.readouterr().out
    assert main([str(path), f"results_dir={out}"]) == 0
    assert (pre / "skills.pt").read_bytes() == skills


def test_failed_runs_are_reported_and_the_rest_finish(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    path = write_sweep(tmp_path, tasks=["PushEnv-A"],
                       axes={"mode": {"ok": [], "broken": ["method.fail=true"]}})
    out = tmp_path / "out"
    assert main([str(path), f"results_dir={out}"]) == 1
    text = capsys.readouterr().out
    assert "RuntimeError: example failure on purpose" in text
    status = results.runs(out / "smoke").set_index(["method", "task", "variant"]).status
    assert (status.xs("ok", level="variant") == "complete").all()
    broken = status.xs("broken", level="variant")
    assert (broken.drop(index=["PushEnv", "TidyEnv"], level="task", errors="ignore") == "failed").all()
    assert "example failure on purpose" in results.runs(out / "smoke").error.dropna().iloc[0]
    assert "4/6 jobs complete, 2 failed" in text
    assert "log: above (in-process)" in text


def test_failed_pretraining_fails_its_target_runs(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_sweep(tmp_path, methods=["example-skills"], tasks=["PushEnv-A", "PushEnv-B"])
    original = ExampleSkills.end_episode

    def broken(self, episode: Episode, phase: Phase) -> dict[str, float]:
        if phase == "pretrain":
            raise RuntimeError("pre-training broke")
        return original(self, episode, phase)

    monkeypatch.setattr(ExampleSkills, "end_episode", broken)
    assert main([str(path), f"results_dir={tmp_path / 'out'}"]) == 1
    text = capsys.readouterr().out
    assert "pre-training broke" in text
    assert text.count("its pre-training example-skills/PushEnv/default/seed0 failed") >= 2


def test_changed_config_is_refused_not_mixed(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = write_sweep(tmp_path, methods=["example-flat"], tasks=["PushEnv-A"])
    out = tmp_path / "out"
    assert main([str(path), f"results_dir={out}"]) == 0
    capsys.readouterr()
    assert main([str(path), f"results_dir={out}", "budget.eval_episodes=2"]) == 2
    text = capsys.readouterr().err
    assert "different config: budget.eval_episodes: 1 on disk, 2 now" in text


def test_a_partial_run_under_other_env_code_is_refused(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    path = write_sweep(tmp_path, methods=["example-flat"], tasks=["PushEnv-A"])
    out = tmp_path / "out"
    assert main([str(path), f"results_dir={out}"]) == 0
    (run_dir,) = [p for _, p in results.run_dirs(out / "smoke")]
    status = json.loads((run_dir / "status.json").read_text())
    (run_dir / "status.json").write_text(json.dumps({**status, "state": "running", "env": "0" * 12}))
    capsys.readouterr()
    assert main([str(path), f"results_dir={out}"]) == 2
    assert "other env code (env fingerprint 000000000000" in capsys.readouterr().err
    assert main([str(path), f"results_dir={out}", "resume_across_env=true"]) == 0
    assert results.is_complete(run_dir)


def _sweep_process(path: Path, out: Path, launcher: str, log: Path,
                   ignore_sigint: bool = False) -> subprocess.Popen:
    """The sweep CLI in a process of its own, with the example methods registered; with
    `ignore_sigint`, started as `nohup ... &` from a script starts it (SIGINT ignored)."""
    code = ("import sys, test_sweep; from slidebench.sweep.__main__ import main; "
            "sys.exit(main(sys.argv[1:]))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    with open(log, "w") as f:   # a file, not a pipe: jobs outliving a killed sweep may inherit it
        return subprocess.Popen([sys.executable, "-c", code, str(path), f"results_dir={out}",
                                 f"launcher={launcher}"], env=env, stdout=f, stderr=subprocess.STDOUT,
                                preexec_fn=(lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
                                if ignore_sigint else None)


def _kill_midway(proc: subprocess.Popen, root: Path, complete: int, log: Path, timeout: float = 120,
                 sig: signal.Signals = signal.SIGKILL) -> None:
    """kill -9 (or `sig`) the sweep once `complete` runs are done and another has a checkpoint
    but is not."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        states = [(results.status(p), (p / "checkpoint.pt").is_file()) for _, p in results.run_dirs(root)]
        done = sum(s == "complete" for s, _ in states)
        partial = any(s != "complete" and ckpt for s, ckpt in states)
        if done >= complete and partial:
            proc.send_signal(sig)
            proc.wait(timeout=60)
            return
        assert proc.poll() is None, f"the sweep ended before it could be killed:\n{log.read_text()}"
        time.sleep(0.01)
    proc.kill()
    raise AssertionError("timed out waiting for the sweep to get midway")


LONGER = ["budget.pretrain_iters=40", "budget.target_iters=100", "budget.eval_every=20",
          "budget.eval_episodes=1", "budget.checkpoint_every=20"]


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["debug", "local"])
def test_kill_9_then_rerun_matches_an_uninterrupted_sweep(tmp_path: Path, launcher: str) -> None:
    """debug: the killed runs resume from their checkpoints. local: the killed sweep's jobs live
    on (submitit's local jobs outlive it); the rerun waits for them instead of racing them."""
    path = write_sweep(tmp_path, methods=["example-skills"], tasks=["PushEnv-A", "PushEnv-B"],
                       overrides=LONGER, defaults={"scale": "smoke", "local": {"max_parallel": 2}})
    reference = tmp_path / "reference"
    assert main([str(path), f"results_dir={reference}", "launcher=debug"]) == 0
    out, log = tmp_path / "out", tmp_path / "sweep.log"
    _kill_midway(_sweep_process(path, out, launcher, log), out / "smoke", complete=1, log=log)
    again = _sweep_process(path, out, launcher, log)
    assert again.wait(timeout=300) == 0, log.read_text()
    assert curves(out / "smoke") == curves(reference / "smoke")
    frame = results.load(out / "smoke")
    assert not frame.duplicated(["method", "task", "variant", "seed", "iteration"]).any()
    assert (frame.groupby(["method", "task", "seed"]).size() == 6).all()
    assert set(frame.status) == {"complete"}
    if launcher == "local":
        assert len(list((out / "smoke" / "mini" / ".submitit").glob("*/*_log.out"))) >= 3


@pytest.mark.slow
def test_kill_stops_a_background_sweep_and_its_jobs(tmp_path: Path) -> None:
    """A sweep started with SIGINT ignored (`nohup ... &` from a script) still stops on a plain
    `kill`, cancelling its local jobs; the same command then resumes them."""
    path = write_sweep(tmp_path, methods=["example-skills"], tasks=["PushEnv-A", "PushEnv-B"],
                       overrides=LONGER, defaults={"scale": "smoke", "local": {"max_parallel": 1}})
    out, log = tmp_path / "out", tmp_path / "sweep.log"
    proc = _sweep_process(path, out, "local", log, ignore_sigint=True)
    _kill_midway(proc, out / "smoke", complete=1, log=log, sig=signal.SIGTERM)
    assert proc.returncode == 130, log.read_text()
    runs = [p for _, p in results.run_dirs(out / "smoke") if results.status(p) != "complete"]
    assert runs
    deadline = time.time() + 30
    for run_dir in runs:          # the cancelled job no longer holds its run directory
        fd = os.open(run_dir / ".lock", os.O_RDWR | os.O_CREAT)
        try:
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    assert time.time() < deadline, f"{run_dir}: its job still runs"
                    time.sleep(0.1)
        finally:
            os.close(fd)
    assert "cancelled 1 running jobs" in log.read_text()
    again = _sweep_process(path, out, "local", log)
    assert again.wait(timeout=300) == 0, log.read_text()
    assert set(results.load(out / "smoke").status) == {"complete"}


def test_a_run_held_by_another_process_is_waited_for(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    """A run directory locked by a live process (a killed sweep's job) is not written twice."""
    path = write_sweep(tmp_path, methods=["example-flat"], tasks=["PushEnv-A"])
    run_dir = tmp_path / "out" / "smoke" / "mini" / "example-flat" / "PushEnv-A" / "default" / "seed0"
    holder = subprocess.Popen(       # holds the run directory's lock (a flock) for 3 s
        [sys.executable, "-c", "import fcntl, os, sys, time\n"
         "os.makedirs(sys.argv[1], exist_ok=True)\n"
         "fd = os.open(os.path.join(sys.argv[1], '.lock'), os.O_RDWR | os.O_CREAT)\n"
         "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(3)",
         str(run_dir)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    started = time.time()
    assert main([str(path), f"results_dir={tmp_path / 'out'}"]) == 0
    assert time.time() - started >= 2
    assert "1 jobs are being run by another process" in capsys.readouterr().out
    assert holder.wait() == 0 and results.status(run_dir) == "complete"


@pytest.mark.slow
def test_slide_ablation_sweep_from_the_command_line(tmp_path: Path) -> None:
    tiny = ["budget.pretrain_iters=40", "budget.target_iters=20", "budget.eval_every=20",
            "budget.eval_episodes=1", "budget.checkpoint_every=20", "method.stage.warmup=10",
            "method.episode_buffer=16", "method.generator_learner.batch_size=8",
            "method.sac.batch_size=16", "method.dqn.batch_size=16"]
    result = subprocess.run(
        [sys.executable, "-m", "slidebench.sweep", str(sweeps_dir() / "ablation_skills.yaml"),
         "scale=smoke", "launcher=debug", "variants=[K1,K4]", "seeds=[0]",
         f"results_dir={tmp_path}", *tiny], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    frame = results.load(tmp_path / "smoke")
    assert set(frame.variant) == {"K1", "K4"} and set(frame.status) == {"complete"}
    assert np.isfinite(frame.average_return).all()
    for variant, k in (("K1", 1), ("K4", 4)):
        run_dir = tmp_path / "smoke" / "ablation_skills" / "slide" / "PushEnv-A" / variant / "seed0"
        cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
        assert cfg["method"]["n_skills"] == k


def test_results_frame_is_what_the_figures_read(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, methods=["example-flat"], tasks=["PushEnv-A"])
    assert main([str(path), f"results_dir={tmp_path / 'out'}"]) == 0
    frame = results.load(tmp_path / "out" / "smoke")
    assert frame.dtypes["seed"] == np.int64 and frame.dtypes["iteration"] == np.int64
    assert pd.api.types.is_float_dtype(frame.average_return)


# --- a real Slurm (nox -s slurm stands one up on localhost; skipped elsewhere) -----------------

needs_slurm = pytest.mark.skipif(os.environ.get("SLIDEBENCH_SLURM") != "1",
                                 reason="needs the local Slurm of `nox -s slurm` (SLIDEBENCH_SLURM=1)")


@needs_slurm
def test_slurm_smoke_sweep(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "slidebench.sweep", str(sweeps_dir() / "ablation_skills.yaml"),
         "scale=smoke", "launcher=slurm", "variants=[K4,K16]", "seeds=[0]", "slurm.mem_gb=1",
         f"results_dir={tmp_path}"], capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    runs = results.runs(tmp_path / "smoke")
    assert len(runs) == 4 and set(runs.status) == {"complete"}     # 2 pre-training jobs, 2 runs
    frame = results.load(tmp_path / "smoke")
    assert set(frame.variant) == {"K4", "K16"} and np.isfinite(frame.average_return).all()
    logs = list((tmp_path / "smoke" / "ablation_skills" / ".submitit").glob("*/*_log.out"))
    assert len(logs) == 4
    accounting = subprocess.run(["sacct", "-n", "-X", "-o", "JobName%40,State", "-S", "now-1hours"],
                                capture_output=True, text=True, check=True).stdout
    assert "slidebench-ablation_skills" in accounting


@needs_slurm
def test_slurm_preempted_run_is_requeued_and_resumes_exactly(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    path = write_sweep(tmp_path, methods=["example-flat"], tasks=["PushEnv-A"],
                       overrides=["budget.target_iters=400", "budget.eval_every=20",
                                  "budget.eval_episodes=1", "budget.checkpoint_every=20"])
    assert main([str(path), f"results_dir={tmp_path / 'reference'}"]) == 0
    sweep, plan = prepare(str(path), ["launcher=slurm", "slurm.mem_gb=1", f"results_dir={tmp_path / 'out'}"])
    job = launch.make_executor(sweep).submit(launch.RunJob(plan[0].to_run_config(), plan[0].imports))
    deadline = time.time() + 300
    while not (plan[0].path / "checkpoint.pt").is_file():
        assert time.time() < deadline and not job.done(), job.stderr()
        time.sleep(0.2)
    job._interrupt()                 # what Slurm sends on preemption: SIGTERM, then USR2
    assert Path(job.result()) == plan[0].path
    log = job.stdout() or ""
    assert "preempted" in log and "Requeued" in (job.stderr() or "") + log
    reference = tmp_path / "reference" / "smoke" / "mini" / "example-flat" / "PushEnv-A" / "default" / "seed0"
    assert (plan[0].path / "eval.csv").read_text() == (reference / "eval.csv").read_text()


@pytest.mark.parametrize("overrides, message", [
    (["method=example-flat", "pretrain_only=true"], "'example-flat' has no pre-training stage"),
    (["method=example-skills", "pretrain_only=true", "budget.pretrain_iters=0"], "no pre-training stage"),
    (["method=example-skills", "pretrain_only=yes"], "pretrain_only: got 'yes'"),
])
def test_run_pretrain_only_is_checked(tmp_path: Path, run_config, overrides: list[str], message: str) -> None:
    from slidebench.run import run
    with pytest.raises(ValueError, match=message):
        run(run_config(f"run_dir={tmp_path / 'r'}", *overrides))


def test_a_job_that_ended_without_a_result_is_reported_with_why() -> None:
    from submitit.core.utils import UncompletedJobError

    from slidebench.sweep.launch import _describe

    err = UncompletedJobError("Job 9815 (task: 0) with path /x/9815_0_result.pkl (log: /x/9815.err)\n"
                              "has not produced any output (state: TIMEOUT)\nError stream produced:\n")
    assert _describe(err) == ("Job 9815 (task: 0) with path /x/9815_0_result.pkl (log: /x/9815.err) "
                              "has not produced any output (state: TIMEOUT)")
