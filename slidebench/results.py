"""Sweep results on disk -> pandas, and the small run-directory helpers the sweep runner shares.

Layout (written by `python -m slidebench.sweep`; a sweep at scale S with `results_dir=R` writes
under root = R/S, e.g. results/mini, so that one sweep's runs at two scales never meet):

    <root>/<sweep>/<method>/<task>/<variant>/seed<k>/     one run (the contract of slidebench/run.py)
    <root>/<sweep>/<method>/<family>/<variant>/seed<k>/   a shared pre-training job (no eval rows)

`load(root)` is the one data contract the figures read: one row per evaluation, columns
`RESULT_COLUMNS`. `runs(root)` is one row per run directory (its status, for tables and checks).
This module reads files only: no torch, no MuJoCo, nothing from slidebench.methods.
"""

from __future__ import annotations

import contextlib
import fcntl
import gzip
import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from slidebench.envs.version import env_fingerprint

LOCK_NAME = ".lock"


@dataclass(frozen=True)
class RunKey:
    """Where a run directory sits in the layout."""

    sweep: str
    method: str
    task: str
    variant: str
    seed: int


EVAL_COLUMNS = ("iteration", "average_return", "std_return", "episodes")
"""The columns of a run's eval.csv, in order (written by slidebench/run.py)."""
RUN_KEYS = tuple(f.name for f in fields(RunKey))
"""The columns that identify a run (sweep, method, task, variant, seed): its place in the layout."""
RESULT_COLUMNS = (*RUN_KEYS, *EVAL_COLUMNS, "status")
"""The columns of `load`: the data contract the figures read."""
RUN_COLUMNS = (*RUN_KEYS, "status", "evaluations", "last_iteration", "final_return", "error", "path")


NOT_IDENTITY = ("run_dir", "results_dir", "scale", "pretrained", "progress", "resume_across_env")
"""Config keys that say where a run lives or how it reports, not what it computes (`scale` names
the profile whose budget the run has: the budget itself is part of the identity)."""
NOT_IDENTITY_PREFIX = "record"
INTRODUCED = {"method.partition_bins": 4, "method.dqn.clip_target": False}
"""Config keys added after runs in results/ were recorded, each with the value under which the
code that predates it computes the same thing (`partition_bins` is read only by
`generator=partition`, which came with it; pi_h's TD targets were not clipped before
`clip_target`). A run stored without such a key is the same run as one planned with that value,
so adding a key never orphans the runs already made."""
TARGET_STAGE_ONLY = ("method.dqn.",)
"""Config key prefixes that only the target stage reads (pi_h's DQN): a pre-training-only run
(`pretrain_only`) computes the same skills whatever they say, so changing pi_h never orphans the
pre-training its target runs start from."""


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in tree.items():
        if isinstance(value, Mapping):
            yield from _flatten(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def config_differences(path: Path, cfg: Mapping[str, Any]) -> list[str]:
    """How the config stored in run directory `path` differs from `cfg` on every key that makes a
    run what it is ("key: X on disk, Y now"); empty when they agree or nothing is stored yet. A run
    directory holds one config: resuming, or calling it complete, under another would mix them."""
    stored_path = path / "config.yaml"
    if not stored_path.is_file():
        return []
    stored = dict(_flatten(yaml.safe_load(stored_path.read_text()) or {}))
    planned = dict(_flatten(cfg))
    pretraining = bool(stored.get("pretrain_only")) and bool(planned.get("pretrain_only"))
    keys = sorted(k for k in set(stored) | set(planned)
                  if k not in NOT_IDENTITY and not k.startswith(NOT_IDENTITY_PREFIX)
                  and not (pretraining and k.startswith(TARGET_STAGE_ONLY)))
    return [f"{k}: {stored.get(k, '<unset>')!r} on disk, {planned.get(k, '<unset>')!r} now"
            for k in keys if stored.get(k, INTRODUCED.get(k, "<unset>")) != planned.get(k, "<unset>")]


def conflict_message(path: Path, conflicts: list[str]) -> str:
    """The error text for a run directory whose stored config differs (`config_differences`);
    the caller adds where else to go."""
    more = f" (and {len(conflicts) - 3} more)" if len(conflicts) > 3 else ""
    return (f"{path} holds a run made with a different config: {'; '.join(conflicts[:3])}{more}. "
            "Delete that directory to redo it, or")


def env_differs(path: Path, cfg: Mapping[str, Any]) -> str | None:
    """Why this checkout must not resume the partial run in `path` under `cfg`: its status.json
    names the env code it last ran under (`env`, see envs.version) and that is not this
    checkout's, so its checkpoint's replay and networks come from other physics. None when they
    agree, when `cfg` says `resume_across_env`, when the run is complete or not started, or when
    its status predates the record (session 17)."""
    if cfg.get("resume_across_env") or is_complete(path) or not (path / "checkpoint.pt").is_file():
        return None
    info = status_info(path)
    stored, current = info.get("env"), env_fingerprint()
    if stored is None or stored == current:
        return None
    return (f"{path} holds a partial run made under other env code (env fingerprint {stored} in "
            f"its status.json, {current} in this checkout; its code: {info.get('code')}): resuming "
            "it would continue one run on two physics. Delete that directory to redo it, check out "
            "the code it was made with, or set resume_across_env=true (true | false) to resume it "
            "anyway")


def is_complete(path: Path, needs_skills: bool = False) -> bool:
    """Its status says complete (and, for a pre-training job, its skills.pt is there: results/ in
    git keeps a finished job's status without the skills, so a fresh clone redoes it)."""
    return status(path) == "complete" and (not needs_skills or (path / "skills.pt").is_file())


def status(path: Path) -> str:
    """A run directory's state: complete | running | failed (from status.json) or pending (none).

    "running" means started and not complete: live, or interrupted and resumable.
    """
    try:
        return str(json.loads((path / "status.json").read_text()).get("state", "pending"))
    except (FileNotFoundError, json.JSONDecodeError):
        return "pending"


def status_info(path: Path) -> dict[str, object]:
    """The whole status.json (empty if there is none yet)."""
    try:
        return dict(json.loads((path / "status.json").read_text()))
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def complete_lines(path: Path) -> list[str]:
    """The lines of a file that were written whole (a line still being appended is left out)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return []
    lines = text.split("\n")
    return [line for line in lines[:-1] if line]   # the last piece has no newline yet


METRICS_ARCHIVE = "metrics.jsonl.gz"
"""How results/ in git keeps a finished paper-budget run's metrics.jsonl (~40 MB of JSON per 500k
pre-training iterations, ~4 MB compressed); `metrics_file` finds either."""


def metrics_file(path: Path) -> Path | None:
    """A run directory's metrics.jsonl, else its gzip archive, else None."""
    for name in ("metrics.jsonl", METRICS_ARCHIVE):
        if (path / name).is_file():
            return path / name
    return None


def read_text(file: Path) -> str:
    """A text file's content, decompressed when its name ends in .gz."""
    if file.suffix == ".gz":
        with gzip.open(file, "rt") as f:
            return f.read()
    return file.read_text()


def read_eval(path: Path) -> pd.DataFrame:
    """eval.csv of one run directory as a frame (`EVAL_COLUMNS`)."""
    lines = complete_lines(path / "eval.csv")
    columns = list(EVAL_COLUMNS)
    if len(lines) <= 1:
        return pd.DataFrame({c: pd.Series(dtype="int64" if c in ("iteration", "episodes") else "float64")
                             for c in columns})
    rows = [line.split(",") for line in lines[1:]]
    frame = pd.DataFrame(rows, columns=lines[0].split(","))[columns]
    return frame.astype({"iteration": "int64", "average_return": "float64", "std_return": "float64",
                         "episodes": "int64"})


def run_dirs(root: str | Path) -> list[tuple[RunKey, Path]]:
    """Every run directory under a results root, sorted by its place in the layout."""
    found = []
    for path in Path(root).glob("*/*/*/*/seed*"):
        sweep, method, task, variant = path.parts[-5:-1]
        seed = path.name[len("seed"):]
        hidden = any(part.startswith(".") for part in (sweep, method, task, variant))
        if hidden or not path.is_dir() or not seed.isdigit():
            continue
        found.append((RunKey(sweep, method, task, variant, int(seed)), path))
    return sorted(found, key=lambda item: (item[0].sweep, item[0].method, item[0].task,
                                           item[0].variant, item[0].seed))


def load(root: str | Path, sweep: str | None = None) -> pd.DataFrame:
    """All evaluations under a results root (one scale's folder), long form: one row per (run,
    evaluation).

    Columns: `RESULT_COLUMNS` (sweep, method, task, variant, seed, iteration, average_return,
    std_return, episodes, status). `status` is the run's (see `status`): filter on "complete" for
    final figures. Pre-training jobs have no evaluations, so they add no rows.
    """
    frames = []
    for key, path in run_dirs(root):
        if sweep is not None and key.sweep != sweep:
            continue
        evals = read_eval(path)
        if evals.empty:
            continue
        for column, value in {**vars(key), "status": status(path)}.items():
            evals[column] = value
        frames.append(evals)
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype="int64" if c in ("seed", "iteration", "episodes")
                                          else "float64" if "return" in c else "object")
                             for c in RESULT_COLUMNS})
    frame = pd.concat(frames, ignore_index=True)
    return frame[list(RESULT_COLUMNS)].astype({"seed": "int64"})


def runs(root: str | Path = "results", sweep: str | None = None) -> pd.DataFrame:
    """One row per run directory: `RUN_COLUMNS` (status, evaluations so far, final return, error)."""
    rows = []
    for key, path in run_dirs(root):
        if sweep is not None and key.sweep != sweep:
            continue
        evals = read_eval(path)
        info = status_info(path)
        rows.append({**vars(key), "status": status(path), "evaluations": len(evals),
                     "last_iteration": int(evals.iteration.iloc[-1]) if len(evals) else None,
                     "final_return": float(evals.average_return.iloc[-1]) if len(evals) else None,
                     "error": info.get("error"), "path": str(path)})
    return pd.DataFrame(rows, columns=list(RUN_COLUMNS))


@contextlib.contextmanager
def run_lock(path: Path) -> Iterator[None]:
    """Hold the run directory's lock while writing it (waits while another process holds it).

    A sweep killed with -9 can leave its runs going (submitit's local jobs outlive it); the same
    command started again must not write the same directory twice at once. The lock is an
    flock: the kernel drops it when its holder dies, so a crash never leaves it stale.
    """
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def is_locked(path: Path) -> bool:
    """Whether a live process holds this run directory's lock right now."""
    if not (path / LOCK_NAME).is_file():
        return False
    fd = os.open(path / LOCK_NAME, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False
