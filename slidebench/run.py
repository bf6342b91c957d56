"""One run from the command line: `python -m slidebench.run method=slide task=PushEnv-A seed=0`.

The run directory holds everything the run wrote and nothing is written outside it:
  config.yaml     the resolved config
  eval.csv        iteration, average_return, std_return, episodes (target-stage evaluations)
  metrics.jsonl   training metrics, one JSON object per training episode
  skills.pt       the pre-training artifact, the skills before any finetuning (reusable with
                  `pretrained=PATH`; a run that started from `pretrained` skills writes none)
  checkpoint.pt   networks, optimisers, replay, RNG states and loop counters (resume exactly)
  recordings/     MCAP trajectories: evaluation rounds and pre-training samples (slidebench/record)
  status.json     written last: {"state": "complete", "code": <git commit>, "code_history":
                  [every commit that worked on the run, when resumed under newer code],
                  "env": <envs.version.env_fingerprint(): a partial run is resumed only under
                  the same env code unless resume_across_env=true>,
                  "compile_fallbacks": [learner functions that ran eagerly: compiling failed], ...}
A complete run is not repeated; a partial one resumes from its checkpoint. Either only under the
config it was made with: another config for the same run directory is an error naming the keys.
`pretrain_only=true` stops after pre-training (skills.pt written, no eval rows): a sweep's shared
pre-training job, whose skills.pt every target run of that family and seed loads with `pretrained`.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Literal

import hydra
import numpy as np
import torch
from hydra import compose, initialize_config_module
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

import slidebench.conf  # noqa: F401  (registers the learner config nodes)
from slidebench import methods, results
from slidebench.config import FOLDER_NAME, build
from slidebench.core import EnvInfo, Phase
from slidebench.envs.registry import family_of
from slidebench.envs.spec import env_names, targets
from slidebench.envs.tabletop import EPISODE_STEPS
from slidebench.envs.version import env_fingerprint
from slidebench.learners.flat import compile_fallbacks
from slidebench.loop import Budget, Loop, LoopLogger
from slidebench.methods.protocol import Method
from slidebench.methods.schema import config_of, configure
from slidebench.record import Recorder, recorder_from_config

CONF = Path(__file__).resolve().parent / "conf"
SEED_RANGE = 2**63                 # numpy's and torch's seeds: non-negative and below 2**63


@dataclass(frozen=True)
class RunConfig:
    """The top level of a run's config (slidebench/conf/run.yaml documents each key), checked by
    `config.build`: an unknown key, a wrong type or an out-of-range value is one ValueError
    naming the key. Checks that need more than the values (a method's own keys, CUDA, files on
    disk) are `validate`'s."""

    task: str
    seed: int
    device: Literal["cpu", "cuda"]
    compile: bool | None
    threads: int
    run_dir: str | None
    results_dir: str
    pretrained: str | None
    pretrain_only: bool
    resume_across_env: bool
    progress: bool
    record: bool
    record_pretrain_every: int
    record_eval_episodes: int | None
    scale: str
    budget: Budget
    method: dict[str, Any]

    def __post_init__(self) -> None:
        if self.task not in targets():
            families = [n for n in env_names() if n not in targets()]
            raise ValueError(f"task: got {self.task!r}, expected a target task: "
                             f"{', '.join(targets())} (the families {', '.join(families)} are "
                             "pre-training spaces, not targets)")
        for key, lowest in (("seed", 0), ("threads", 1)):
            if not lowest <= getattr(self, key) < SEED_RANGE:
                raise ValueError(f"{key}: got {getattr(self, key)!r}, expected an integer in "
                                 f"[{lowest}, 2**63)")
        if self.record_pretrain_every < 0:
            raise ValueError(f"record_pretrain_every: got {self.record_pretrain_every!r}, expected "
                             "a non-negative integer (iterations; 0 records no pre-training episodes)")
        if self.record_eval_episodes is not None and self.record_eval_episodes < 0:
            raise ValueError(f"record_eval_episodes: got {self.record_eval_episodes!r}, expected "
                             "null (all) or a non-negative integer")
        for field, value in vars(self.budget).items():   # stricter than the loop's (benchmarks)
            if value < (1 if field != "pretrain_iters" else 0):
                raise ValueError(f"budget.{field}: got {value}, expected a positive integer")
        if self.budget.eval_every < EPISODE_STEPS:   # rounds run at episode ends: one per episode
            raise ValueError(f"budget.eval_every: got {self.budget.eval_every}, expected at least "
                             f"{EPISODE_STEPS} (one episode; evaluations run between episodes)")
        if not FOLDER_NAME.match(self.scale):
            raise ValueError(f"scale: got {self.scale!r}, expected a profile name (a folder name: "
                             "letters, digits, _ and .), as slidebench/conf/scale/*.yaml set it")

    @property
    def path(self) -> Path:
        """The run directory: `run_dir`, or the default place under `results_dir`."""
        return Path(self.run_dir or Path(self.results_dir) / self.scale / "runs"
                    / self.method["name"] / self.task / f"seed{self.seed}")


def atomic_write(path: Path, data: bytes | Callable[[BinaryIO], object]) -> None:
    """Write a file so that a crash, even of the machine, leaves either the old or the new content,
    never half: `data` is the bytes, or a function that writes them to the open file (e.g. a
    `torch.save`, so a large checkpoint is not held twice in memory)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        if isinstance(data, bytes):
            f.write(data)
        else:
            data(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def validate(cfg: Mapping[str, Any]) -> tuple[Budget, Path]:
    """Check every value before any compute; returns the budget and run directory."""
    top = build(RunConfig, cfg, "")
    if top.device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device: 'cuda' requested but torch.cuda.is_available() is False")
    name = top.method["name"]
    constructor = methods.get(name)
    configure(config_of(constructor), top.method, top.device)  # every method.* key checked
    if top.pretrained is not None and not Path(top.pretrained).is_file():
        raise ValueError(f"pretrained: no file at {top.pretrained!r}")
    pretrains = getattr(constructor, "pretrains", False)
    if top.pretrained is not None and not pretrains:
        raise ValueError(f"pretrained: method {name!r} has no pre-training stage, "
                         "so there are no skills to load")
    if top.pretrain_only and not (pretrains and top.budget.pretrain_iters > 0
                                  and top.pretrained is None):
        raise ValueError(f"pretrain_only: method {name!r} has no pre-training stage "
                         "here (it needs pretrains, budget.pretrain_iters > 0 and no pretrained)")
    for key in ("results_dir", "run_dir"):
        blocked = _file_on_path(getattr(top, key))
        if blocked is not None:
            raise ValueError(f"{key}: got {getattr(top, key)!r}, expected a directory path, but "
                             f"{blocked} is a file")
    return top.budget, top.path


def _file_on_path(value: Any) -> Path | None:
    """The first existing non-directory on the way to directory `value` (None when clear)."""
    if value is None:
        return None
    path = Path(value)
    for part in [*reversed(path.parents), path]:
        if part.exists() and not part.is_dir():
            return part
    return None


def with_compile(method_cfg: Mapping[str, Any], compile: bool | None) -> dict[str, Any]:
    """The method config with every learner section's `compile` set to the run's switch."""
    if compile is None:
        return dict(method_cfg)
    return {key: {**value, "compile": compile} if isinstance(value, Mapping) and "compile" in value
            else value for key, value in method_cfg.items()}


def method_factory(cfg: Mapping[str, Any]) -> Callable[[EnvInfo], Method]:
    """The `EnvInfo -> Method` constructor the loop calls, for a resolved run config."""
    constructor = methods.get(cfg["method"]["name"])
    method_cfg = with_compile(cfg["method"], cfg["compile"])

    def make(info: EnvInfo) -> Method:
        return constructor(info, method_cfg, cfg["seed"], cfg["device"])

    return make


@dataclass
class Checkpoint:
    """What checkpoint.pt holds: the loop's state (method, random streams, counters), the
    process's torch RNG, every code version that worked on the run (oldest first), how many
    rows of eval.csv and metrics.jsonl had been written when it was taken, and the wall seconds
    the run had taken up to it, summed over the processes that worked on it (0 in checkpoints
    written before it was kept)."""

    loop: dict[str, Any]
    torch_rng: torch.Tensor
    code: list[str]
    rows: dict[str, int]
    seconds: float = 0.0


def load_checkpoint(path: Path) -> Checkpoint:
    """A checkpoint.pt as written by `RunDir.save_checkpoint` (on the CPU)."""
    return Checkpoint(**torch.load(path, map_location="cpu", weights_only=False))


class RunDir:
    """Every file of one run directory (see the module docstring) and how each is written."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.mkdir(parents=True, exist_ok=True)
        self.config = path / "config.yaml"
        self.eval_csv = path / "eval.csv"
        self.metrics = path / "metrics.jsonl"
        self.checkpoint = path / "checkpoint.pt"
        self.skills = path / "skills.pt"
        self.status = path / "status.json"

    def write_config(self, cfg: Mapping[str, Any]) -> None:
        atomic_write(self.config, OmegaConf.to_yaml(OmegaConf.create(dict(cfg))).encode())

    def start(self) -> None:
        """A fresh start: drop whatever a crash before the first checkpoint left."""
        atomic_write(self.eval_csv, (",".join(results.EVAL_COLUMNS) + "\n").encode())
        atomic_write(self.metrics, b"")

    def add_eval(self, iteration: int, returns: list[float]) -> float:
        """Append one evaluation round's row; returns its mean return."""
        row = (iteration, float(np.mean(returns)), float(np.std(returns)), len(returns))
        self._append(self.eval_csv, ",".join(map(str, row)) + "\n")
        return row[1]

    def add_metrics(self, phase: str, iteration: int, metrics: Mapping[str, float]) -> None:
        self._append(self.metrics, json.dumps({"phase": phase, "iteration": iteration,
                                               **metrics}) + "\n")

    def save_skills(self, skills: Mapping[str, Any]) -> None:
        atomic_write(self.skills, lambda f: torch.save(skills, f))

    def save_checkpoint(self, loop: Loop, code: list[str], seconds: float) -> None:
        ck = Checkpoint(loop.state_dict(), torch.get_rng_state(), code,
                        {"eval": self._rows(self.eval_csv), "metrics": self._rows(self.metrics)},
                        round(seconds, 1))
        atomic_write(self.checkpoint, lambda f: torch.save(vars(ck), f))

    def resume(self) -> Checkpoint | None:
        """The checkpoint, if any, with eval.csv and metrics.jsonl cut back to the rows written
        when it was taken (what a crash after it wrote again on the way)."""
        if not self.checkpoint.is_file():
            return None
        ck = load_checkpoint(self.checkpoint)
        self._truncate(self.eval_csv, ck.rows["eval"])
        self._truncate(self.metrics, ck.rows["metrics"])
        return ck

    def write_status(self, state: str, **info: Any) -> None:
        atomic_write(self.status, json.dumps({"state": state, **info}, indent=1).encode())

    @staticmethod
    def _rows(path: Path) -> int:
        return sum(1 for _ in open(path)) if path.is_file() else 0

    @staticmethod
    def _truncate(path: Path, rows: int) -> None:
        if path.is_file():
            lines = path.read_text().splitlines(keepends=True)[:rows]
            atomic_write(path, "".join(lines).encode())

    @staticmethod
    def _append(path: Path, line: str) -> None:
        with open(path, "a") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())


class RunLogger(LoopLogger):
    """A run's `LoopLogger`: evaluations to eval.csv (not in a pre-training-only job), episode
    metrics to metrics.jsonl, checkpoints to checkpoint.pt, and at the stage boundary the skills
    as pre-training left them to skills.pt (a run that loaded `pretrained` skills has none of its
    own: later ones are finetuned on the target); the progress bar follows. `seconds()` is the
    run's wall time so far: this process's, plus what the checkpoint it resumed from had taken
    (work redone after a crash counts once), so status.json's `seconds` is the run's cost
    however many times it was resumed."""

    def __init__(self, rundir: RunDir, own_skills: bool, evaluations: bool, code: list[str]
                 ) -> None:
        self.rundir = rundir
        self.bar: tqdm | None = None   # the run's progress bar, once there is one
        self.own_skills, self.evaluations = own_skills, evaluations
        self.code = code   # every code version that worked on this run, oldest first
        self.last_eval: float | None = None
        self.started, self.seconds_before = time.time(), 0.0

    def seconds(self) -> float:
        return self.seconds_before + time.time() - self.started

    def evaluated(self, iteration: int, returns: list[float]) -> None:
        if self.evaluations:
            self.last_eval = self.rundir.add_eval(iteration, returns)
            if self.bar is not None:
                self.bar.set_postfix(eval_return=f"{self.last_eval:.2f}")

    def trained(self, phase: Phase, iteration: int, metrics: dict[str, float]) -> None:
        self.rundir.add_metrics(phase, iteration, metrics)

    def checkpoint(self, loop: Loop) -> None:
        if (self.own_skills and loop.state.phase == "target" and loop.method.pretrains
                and not self.rundir.skills.is_file()):
            self.rundir.save_skills(loop.method.skills_state_dict())
        self.rundir.save_checkpoint(loop, self.code, self.seconds())


def code_version(root: Path | None = None) -> str:
    """The code a run ran, for status.json: the checkout's git commit, with "-dirty" when its
    code (slidebench/, tasks/) has uncommitted changes or untracked files (a new method module
    counts), or the package version outside a checkout. A result committed under results/ can
    then be traced to the code that made it."""
    root = root or Path(__file__).resolve().parents[1]
    git = ["git", "-C", str(root)]
    try:
        commit, dirty = (subprocess.run([*git, *args], capture_output=True, text=True, check=True,
                                        timeout=30).stdout.strip()
                         for args in (["rev-parse", "HEAD"],
                                      ["status", "--porcelain", "--untracked-files=normal",
                                       "--", "slidebench", "tasks"]))
    except (OSError, subprocess.SubprocessError):
        return f"slidebench {importlib.metadata.version('slidebench')}"
    return commit + ("-dirty" if dirty else "")


def setup_torch(cfg: Mapping[str, Any]) -> None:
    """Process-wide torch settings of a run: its thread count, its seed, and denormal floats
    flushed to zero. Adam's moments of parameters whose gradients have gone to zero decay into
    denormals within about a thousand updates, and CPU arithmetic on denormals is slow: measured
    in `bench iteration`, one SAC update on the run's own replay took 2.2 ms flushed against
    2.8-2.9 ms not (values below 1.2e-38 become 0; runs stay deterministic)."""
    torch.set_num_threads(cfg["threads"])
    torch.manual_seed(cfg["seed"])
    torch.set_flush_denormal(True)
    # torch.compile's own tracing calls a deprecated torch.jit API, one warning per compiled
    # graph: noise to a user, nothing they can act on; every other warning still shows
    warnings.filterwarnings("ignore", message=r"`torch\.jit\.script_method` is deprecated",
                            category=DeprecationWarning)


def run(cfg: Mapping[str, Any]) -> Path:
    """Run (or resume, or skip if complete) one run; returns its directory."""
    budget, path = validate(cfg)
    started_here = (path / "checkpoint.pt").is_file() or results.is_complete(path)
    conflicts = results.config_differences(path, cfg) if started_here else []
    if conflicts:
        raise ValueError(f"run_dir: {results.conflict_message(path, conflicts)} use another "
                         "run_dir=PATH")
    changed = results.env_differs(path, cfg)
    if changed:
        raise ValueError(f"resume_across_env: {changed}")
    created = not path.exists()
    try:
        recorder = recorder_from_config(path, cfg, family_of(cfg["task"]), budget.pretrain_iters)
        return _run(cfg, budget, RunDir(path), recorder)
    except ValueError:
        if created and path.is_dir() and not any(path.rglob("*")):
            shutil.rmtree(path)            # a config refused before compute leaves nothing
        raise


def _run(cfg: Mapping[str, Any], budget: Budget, rundir: RunDir, recorder: Recorder | None
         ) -> Path:
    pretrain_only = bool(cfg.get("pretrain_only", False))
    if results.is_complete(rundir.path, needs_skills=pretrain_only):
        print(f"{rundir.path}: already complete")
        return rundir.path
    setup_torch(cfg)
    fallbacks_before = len(compile_fallbacks())
    if pretrain_only:   # the loop ends right after the stage boundary (one eval, dropped)
        budget = dataclasses.replace(budget, target_iters=0)
    code = code_version()
    logger = RunLogger(rundir, own_skills=cfg["pretrained"] is None,
                       evaluations=not pretrain_only, code=[code])
    loop = Loop(method_factory(cfg), cfg["task"], cfg["seed"], budget, logger,
                observers=[recorder] if recorder is not None else [])
    # only once the method is built: an error it raises is one line, not one after a bar; a
    # method without pre-training never runs that stage, so its bar covers the target stage only
    pretrain_steps = budget.pretrain_iters if loop.method.pretrains else 0
    bar = logger.bar = tqdm(total=budget.target_iters + pretrain_steps, disable=not cfg["progress"],
                            desc=f"{cfg['method']['name']} {cfg['task']} seed{cfg['seed']}", unit="it")
    # written once the method has been built from it: a config it rejects is not stored
    rundir.write_config(cfg)
    checkpoint = rundir.resume()
    if checkpoint is not None:
        logger.code = list(dict.fromkeys([*checkpoint.code, code]))
        logger.seconds_before = checkpoint.seconds
        loop.load_state_dict(checkpoint.loop)
        torch.set_rng_state(checkpoint.torch_rng)
        bar.update(loop.state.iteration + (pretrain_steps if loop.state.phase == "target" else 0))
    else:
        rundir.start()
        if cfg["pretrained"] is not None:
            loop.method.load_skills(torch.load(cfg["pretrained"], weights_only=False))
            loop.state.phase = "target"
            bar.update(pretrain_steps)
    rundir.write_status("running", family=family_of(cfg["task"]), code=code,
                        code_history=logger.code, env=env_fingerprint())
    loop.run(progress=lambda steps, _m: bar.update(steps))
    bar.close()
    if recorder is not None:
        recorder.close()
    logger.checkpoint(loop)
    rundir.write_status("complete", seconds=round(logger.seconds(), 1),
                        final_return=logger.last_eval, code=code, code_history=logger.code,
                        env=env_fingerprint(), compile_fallbacks=compile_fallbacks()[fallbacks_before:])
    return rundir.path


@hydra.main(config_path="conf", config_name="run", version_base=None)
def main(cfg: DictConfig) -> None:
    try:
        path = run(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    print(summary(path))


def override_error(overrides: list[str]) -> str | None:
    """One line for command-line overrides hydra would refuse with a page of its own (a method
    or scale that does not exist, a key the config does not have), or None when it composes."""
    groups = {group: sorted(f.stem for f in (CONF / group).glob("*.yaml"))
              for group in ("method", "scale")}
    for override in overrides:
        key, _, value = override.partition("=")
        if key in groups and value not in groups[key]:
            return f"{key}: got {value!r}, expected one of {', '.join(groups[key])}"
    with initialize_config_module("slidebench.conf", version_base=None):
        try:
            compose("run", overrides=overrides)
        except Exception as err:           # hydra's composition and override-grammar errors
            text = f"{err}\n{err.__cause__ or ''}"
            missing = re.search(r"full_key: (\S+)", text) if "is not in struct" in text else None
            if missing is None:
                return str(err).strip().splitlines()[0]
            key = missing.group(1)
            parent = key.rpartition(".")[0]
            base = compose("run", overrides=[o for o in overrides
                                             if o.partition("=")[0] in groups])
            section = OmegaConf.select(base, parent) if parent else base
            allowed = sorted(map(str, section.keys())) if isinstance(section, DictConfig) else []
            return f"{key}: not a config key; {parent or 'the top level'} has {', '.join(allowed)}"
    return None


def cli() -> None:
    """`python -m slidebench.run KEY=VALUE ...`: bad overrides are one line and exit 2."""
    words = sys.argv[1:]
    # hydra's own flags (--help, --cfg job, ...) take words that are not overrides: leave them be
    problem = None if any(w.startswith("-") for w in words) else override_error(words)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        raise SystemExit(2)
    main()


def summary(path: Path) -> str:
    """What a finished run left and what to do with it next: the run directory, the last
    evaluation's return, and the replay and Fig. 5 commands where it recorded what they need."""
    status = json.loads((path / "status.json").read_text())
    final = status.get("final_return")
    lines = [f"run directory: {path}",
             "final evaluation return: " + ("none (pre-training only)" if final is None
                                            else f"{final:.3f}")]
    recordings = path / "recordings"
    evals = sorted(recordings.glob("eval-*.mcap"))
    if evals:
        lines.append(f"replay: python -m slidebench.replay {evals[-1]} --episode 0 --out clip.gif")
    if any(recordings.glob("pretrain-*.mcap")):
        lines.append(f"fig. 5: python -m slidebench.figures fig5 {path} --out {path}")
    return "\n".join(lines)


if __name__ == "__main__":
    cli()
