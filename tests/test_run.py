"""End-to-end runs through the hydra config: run directory contract, determinism, resume, errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from example_method import ExampleRandom
from hydra.errors import ConfigCompositionException

from slidebench import methods
from slidebench.envs.version import env_fingerprint
from slidebench.loop import Budget, Loop, LoopLogger
from slidebench.methods.schema import config_of, configure
from slidebench.record import read_episodes
from slidebench.run import code_version, run

TINY = ["budget.pretrain_iters=60", "budget.target_iters=60", "budget.eval_every=20",
        "budget.eval_episodes=1", "budget.checkpoint_every=20", "method.stage.warmup=20",
        "method.n_skills=4", "method.episode_buffer=16", "method.generator_learner.batch_size=8",
        "method.sac.batch_size=16", "method.dqn.batch_size=16"]


@pytest.mark.parametrize("task", ["PushEnv-A", "TidyEnv-B"])
def test_slide_run_writes_the_run_directory(tmp_path: Path, run_config, task: str) -> None:
    path = run(run_config(f"task={task}", f"run_dir={tmp_path / 'run'}", *TINY))
    evals = pd.read_csv(path / "eval.csv")
    assert list(evals.columns[:2]) == ["iteration", "average_return"]
    assert list(evals.iteration) == [0, 20, 40, 60]
    assert np.isfinite(evals.average_return).all()
    status = json.loads((path / "status.json").read_text())
    assert status["state"] == "complete"
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?|slidebench \S+", status["code"]), status["code"]
    assert status["code_history"] == [status["code"]] and status["compile_fallbacks"] == []
    for name in ("config.yaml", "checkpoint.pt", "skills.pt", "metrics.jsonl"):
        assert (path / name).is_file(), name
    phases = {json.loads(line)["phase"] for line in (path / "metrics.jsonl").open()}
    assert phases == {"pretrain", "target"}


class _Crash(Exception):
    pass


@pytest.mark.slow
def test_same_seed_same_curve_and_resume_matches(tmp_path: Path, run_config,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    first = run(run_config(f"run_dir={tmp_path / 'a'}", *TINY))
    second = run(run_config(f"run_dir={tmp_path / 'b'}", *TINY))
    assert (first / "eval.csv").read_text() == (second / "eval.csv").read_text()
    # Crash a third run right after its fifth checkpoint (in the target stage), then resume it.
    plain_run = Loop.run

    def crashing(self: Loop, progress=None) -> None:
        taken = []
        checkpoint = self.logger.checkpoint

        def on_checkpoint(loop: Loop) -> None:
            checkpoint(loop)
            taken.append(loop.state.phase)
            if len(taken) == 5:
                raise _Crash
        self.logger.checkpoint = on_checkpoint  # type: ignore[method-assign]
        plain_run(self, progress)

    monkeypatch.setattr(Loop, "run", crashing)
    monkeypatch.setattr("slidebench.run.code_version", lambda: "an-older-commit")
    with pytest.raises(_Crash):
        run(run_config(f"run_dir={tmp_path / 'c'}", *TINY))
    monkeypatch.undo()
    assert 0 < len(pd.read_csv(tmp_path / "c" / "eval.csv")) < len(pd.read_csv(first / "eval.csv"))
    # the run's cost carries over a resume: say the crashed process had worked for a day
    saved = torch.load(tmp_path / "c" / "checkpoint.pt", weights_only=False)
    assert saved["seconds"] > 0
    torch.save({**saved, "seconds": 86_400.0}, tmp_path / "c" / "checkpoint.pt")
    run(run_config(f"run_dir={tmp_path / 'c'}", *TINY))
    resumed = pd.read_csv(tmp_path / "c" / "eval.csv")
    assert pd.read_csv(first / "eval.csv").equals(resumed)
    assert (first / "metrics.jsonl").read_text() == (tmp_path / "c" / "metrics.jsonl").read_text()
    status = json.loads((tmp_path / "c" / "status.json").read_text())
    assert status["code_history"] == ["an-older-commit", status["code"]]   # resumed by newer code
    assert 86_400 < status["seconds"] < 86_400 + json.loads((first / "status.json").read_text())[
        "seconds"] * 10


def test_a_run_directory_holds_one_config(tmp_path: Path, run_config) -> None:
    """Resuming, or calling a run complete, under another config would mix two runs in one place."""
    path = run(run_config(f"run_dir={tmp_path / 'a'}", *TINY))
    with pytest.raises(ValueError, match=r"run_dir: .* different config: seed: 0 on disk, 1 now"):
        run(run_config(f"run_dir={path}", "seed=1", *TINY))
    only = run(run_config(f"run_dir={tmp_path / 'b'}", "pretrain_only=true", *TINY))
    with pytest.raises(ValueError, match="pretrain_only: True on disk, False now"):
        run(run_config(f"run_dir={only}", *TINY))
    assert run(run_config(f"run_dir={path}", "progress=true", *TINY)) == path   # not identity


def test_a_partial_run_resumes_only_under_its_env_code(tmp_path: Path, run_config) -> None:
    """A checkpoint's replay and networks come from the physics it ran on: resuming it under other
    env code would continue one run on two physics, unless a person says so."""
    path = run(run_config(f"run_dir={tmp_path / 'a'}", *TINY))
    status = json.loads((path / "status.json").read_text())
    assert status["env"] == env_fingerprint()
    (path / "status.json").write_text(json.dumps({**status, "state": "running", "env": "0" * 12}))
    with pytest.raises(ValueError, match=r"resume_across_env: .* other env code \(env fingerprint "
                                         r"000000000000 .*resume_across_env=true \(true \| false\)"):
        run(run_config(f"run_dir={path}", *TINY))
    assert run(run_config(f"run_dir={path}", "resume_across_env=true", *TINY)) == path
    status = json.loads((path / "status.json").read_text())
    assert status["state"] == "complete" and status["env"] == env_fingerprint()
    (path / "status.json").write_text(json.dumps({**status, "env": "0" * 12}))
    assert run(run_config(f"run_dir={path}", *TINY)) == path     # complete: nothing to resume


def test_evaluation_leaves_training_alone(tmp_path: Path, run_config) -> None:
    """How often and how long a skill method is evaluated must not change what it learns (the
    greedy high-level policy draws nothing from the training streams)."""
    tiny = [o for o in TINY if not o.startswith(("budget.eval", "method.episode_buffer",
                                                 "method.generator_learner"))]
    once = run(run_config("method=hrl", f"run_dir={tmp_path / 'a'}", "budget.eval_every=20",
                          "budget.eval_episodes=1", *tiny))
    more = run(run_config("method=hrl", f"run_dir={tmp_path / 'b'}", "budget.eval_every=40",
                          "budget.eval_episodes=3", *tiny))
    assert (once / "metrics.jsonl").read_text() == (more / "metrics.jsonl").read_text()


def test_an_evaluation_round_does_not_depend_on_the_rounds_before(tmp_path: Path,
                                                                   run_config) -> None:
    """eval_every changes which rounds exist, never what they see or return: each round draws
    its initial states from (run seed, round iteration)."""
    tiny = [o for o in TINY if not o.startswith(("budget.eval", "method.episode_buffer",
                                                 "method.generator_learner", "record"))]
    rounds = []
    for every in (20, 40):
        path = run(run_config("method=hrl", f"run_dir={tmp_path / str(every)}", "record=true",
                              f"budget.eval_every={every}", "budget.eval_episodes=3", *tiny))
        by_round: dict[int, list] = {}
        for episode in read_episodes(path, evaluation=True):
            by_round.setdefault(episode.iteration, []).append(episode)
        rounds.append(by_round)
    assert set(rounds[1]) == {0, 40} and set(rounds[1]) < set(rounds[0])
    for iteration, episodes in rounds[1].items():
        for a, b in zip(rounds[0][iteration], episodes, strict=True):
            np.testing.assert_array_equal(a.states, b.states)
            assert a.episode_return == b.episode_return


def test_pretrained_skills_are_reused(tmp_path: Path, run_config) -> None:
    source = run(run_config(f"run_dir={tmp_path / 'src'}", *TINY))
    reuse = run(run_config(f"run_dir={tmp_path / 'reuse'}", f"pretrained={source / 'skills.pt'}",
                           *TINY))
    phases = {json.loads(line)["phase"] for line in (reuse / "metrics.jsonl").open()}
    assert phases == {"target"}
    assert not (reuse / "skills.pt").exists()   # its skills were finetuned on the target: not an artifact


@pytest.mark.parametrize("overrides, message", [
    (["task=PushEnv-Z"], "task"),
    (["task=PushEnv"], "target task"),
    (["device=tpu"], "device"),
    (["seed=-1"], "seed"),
    (["budget.target_iters=0"], "budget.target_iters"),
    (["method.n_skills=0"], "method.n_skills"),
    (["method.generator=gan"], "method.generator"),
    (["+method.sac.not_a_field=1"], "not_a_field"),
    (["method.sac.lr=fast"], "method.sac.lr"),
    (["pretrained=/nonexistent/skills.pt"], "pretrained"),
    (["method=sac", "pretrained=README.md"], "no pre-training stage"),
    (["compile=maybe"], "compile"),
    (["budget.eval_every=5"], "budget.eval_every"),
    (["threads=0"], r"threads: got 0, expected an integer in \[1, 2\*\*63\)"),
    (["seed=18446744073709551616"], "seed: got 18446744073709551616"),
    (["task=[PushEnv-A]"], "task: got"),
    (["record=maybe"], "record: got 'maybe'"),
    (["record_pretrain_every=-3"], "record_pretrain_every"),
    (["method.episode_buffer=0"], "method.episode_buffer: got 0"),
])
def test_bad_values_fail_before_compute(tmp_path: Path, run_config, overrides, message) -> None:
    with pytest.raises(ValueError, match=message):
        run(run_config(f"run_dir={tmp_path / 'bad'}", *overrides))
    assert not (tmp_path / "bad" / "eval.csv").exists()
    assert not (tmp_path / "bad" / "config.yaml").exists()   # a rejected config is not stored


REMOVED = object()


@pytest.mark.parametrize("change, message", [
    ({"sede": 0}, r"unknown key\(s\) 'sede'; allowed: task, seed"),
    ({"budget": REMOVED}, "missing key.*budget"),
    ({"method": ["slide"]}, "method: expected a mapping"),
])
def test_a_malformed_config_mapping_is_one_error(tmp_path: Path, run_config, change, message) -> None:
    # What hydra's composition cannot produce, a caller of run() can (the sweep, a notebook).
    cfg = {**run_config(f"run_dir={tmp_path / 'bad'}"), **change}
    cfg = {k: v for k, v in cfg.items() if v is not REMOVED}
    with pytest.raises(ValueError, match=message):
        run(cfg)
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("overrides", [["method=nope"], ["not_a_key=1"], ["scale=huge"]])
def test_bad_keys_fail_in_composition(run_config, overrides) -> None:
    with pytest.raises(ConfigCompositionException):
        run_config(*overrides)


@pytest.mark.slow
def test_cli_writes_nothing_outside_the_run_dir(tmp_path: Path) -> None:
    work = tmp_path / "cwd"
    work.mkdir()
    result = subprocess.run(
        [sys.executable, "-m", "slidebench.run", f"run_dir={tmp_path / 'run'}", "progress=false",
         *TINY], cwd=work, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert list(work.iterdir()) == []
    assert (tmp_path / "run" / "status.json").is_file()
    # it ends by naming the run directory, the final return and what to run next
    final = pd.read_csv(tmp_path / "run" / "eval.csv")["average_return"].iloc[-1]
    lines = result.stdout.strip().splitlines()[-4:]
    assert lines[0] == f"run directory: {tmp_path / 'run'}"
    assert lines[1] == f"final evaluation return: {final:.3f}"
    assert lines[2].startswith("replay: python -m slidebench.replay ") and "eval-" in lines[2]
    assert lines[3].startswith("fig. 5: python -m slidebench.figures fig5 ")
    bad = subprocess.run([sys.executable, "-m", "slidebench.run", "task=Nope",
                          f"run_dir={tmp_path / 'bad'}"], cwd=work, capture_output=True, text=True)
    assert bad.returncode != 0 and "task" in bad.stderr


def test_progress_bar_of_a_method_without_pretraining_reaches_its_end(
        tmp_path: Path, run_config, capsys: pytest.CaptureFixture[str]) -> None:
    flat = [o for o in TINY if o.startswith(("budget.", "method.stage.", "method.sac."))]
    run(run_config("method=sac", f"run_dir={tmp_path}", "progress=true", *flat))
    bar = capsys.readouterr().err.replace("\r", "\n").splitlines()
    last = [line for line in bar if "it/s" in line or "it]" in line][-1]
    assert "100%" in last and "60/60" in last


class Evals(LoopLogger):
    def __init__(self, into: list[tuple[int, list[float]]]) -> None:
        self.into = into

    def evaluated(self, iteration: int, returns: list[float]) -> None:
        self.into.append((iteration, returns))


def test_example_adapter_registers_and_runs() -> None:
    methods.register("example-random")(ExampleRandom)
    assert "example-random" in methods.methods()
    evals: list[tuple[int, list[float]]] = []
    loop = Loop(lambda info: methods.get("example-random")(info, {}, 0), "PushEnv-B", 0,
                Budget(pretrain_iters=0, target_iters=40, eval_every=20, eval_episodes=2,
                       checkpoint_every=20),
                Evals(evals))
    loop.run()
    assert [it for it, _ in evals] == [0, 20, 40]
    assert all(len(r) == 2 and np.isfinite(r).all() for _, r in evals)
    # declaring no config, it takes the shared stage section and no key of its own
    configure(config_of(ExampleRandom), {"name": "example-random", "stage": {"warmup": 5}})
    with pytest.raises(ValueError, match="unknown key.*'typo'"):
        configure(config_of(ExampleRandom), {"name": "example-random", "typo": 1})


@pytest.mark.parametrize(("words", "names"), [
    (["run_dir={file}"], "run_dir: got"),
    (["results_dir={file}/sub"], "results_dir: got"),
    (["method=slid"], "method: got 'slid', expected one of dads, diayn, hrl, sac, slide, uniform"),
    (["scale=big"], "scale: got 'big', expected one of lab, mini, paper, smoke"),
    (["foo=1"], "foo: not a config key; the top level has budget,"),
    (["method.sac.lrr=1"], "method.sac.lrr: not a config key; method.sac has batch_size,"),
    (["method.n_skills=0", "run_dir={tmp}/fresh"], "method.n_skills: got 0"),
])
@pytest.mark.slow
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path: Path, words: list[str],
                                              names: str) -> None:
    """Each bad input: exit 2, one error line naming the value and the choices, before any
    compute, nothing left behind."""
    file = tmp_path / "a_file"
    file.write_text("")
    words = [w.format(file=file, tmp=tmp_path) for w in words]
    result = subprocess.run([sys.executable, "-m", "slidebench.run", *words], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert result.returncode == 2, result.stderr[-2000:]
    assert len(errors) == 1 and names in errors[0], result.stderr[-2000:]
    assert "Traceback" not in result.stderr and "it/s" not in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_code_version_counts_an_untracked_module_as_dirty(tmp_path: Path) -> None:
    def git(*args: str) -> None:
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "slidebench").mkdir()
    (tmp_path / "slidebench" / "a.py").write_text("")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "c")
    assert not code_version(tmp_path).endswith("-dirty")
    (tmp_path / "slidebench" / "my_method.py").write_text("")
    assert code_version(tmp_path).endswith("-dirty")


def test_runs_silence_only_torch_compiles_deprecation_noise(run_config) -> None:
    import warnings

    from slidebench.run import setup_torch

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        setup_torch(run_config())
        warnings.warn("`torch.jit.script_method` is deprecated. Please switch", DeprecationWarning,
                      stacklevel=1)
        warnings.warn("something else is deprecated", DeprecationWarning, stacklevel=1)
    assert [str(w.message) for w in seen] == ["something else is deprecated"]
