"""Running a planned sweep through submitit: the job callable, the executors, the live status.

launcher=local  submitit.LocalExecutor: one process per run, at most `local.max_parallel` at once
                (default: one per core), torch and BLAS threads 1 per run.
launcher=slurm  submitit's Slurm executor: each batch of ready runs is one job array; a run that
                is preempted or hits its time limit checkpoints, is requeued and resumes.
launcher=debug  submitit.DebugExecutor: runs execute in this process, one after the other.

The sweep process submits a run once the pre-training job it needs is complete (a dependency,
not a repeat), shows done / running / failed / pending counts with an ETA, reports each failure
with its error and log, finishes the other runs, and returns the failures.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import submitit
from tqdm import tqdm

from slidebench import results
from slidebench.run import RunDir, run
from slidebench.sweep.plan import PlannedRun, check_conflicts, plan_states
from slidebench.sweep.spec import Sweep, SweepError

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class RunJob(submitit.helpers.Checkpointable):
    """One planned run as a submitit job.

    Requeued after a timeout or preemption (submitit calls `checkpoint`, which resubmits this
    same callable), it starts again and `slidebench.run.run` resumes from the run directory's last
    checkpoint, exactly; a run already complete returns at once. The run directory's lock keeps
    a second process (e.g. one started by a rerun after the sweep was killed) from writing it
    at the same time.
    """

    def __init__(self, cfg: dict[str, Any], imports: tuple[str, ...] = ()) -> None:
        self.cfg, self.imports = cfg, imports

    def __call__(self) -> str:
        for module in self.imports:      # registers methods defined outside slidebench
            importlib.import_module(module)
        path = Path(self.cfg["run_dir"])
        with results.run_lock(path):
            try:
                return str(run(self.cfg))
            except Exception as err:
                RunDir(path).write_status("failed", error=f"{type(err).__name__}: {err}")
                raise


def cores() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # not Linux
        return os.cpu_count() or 1


def make_executor(sweep: Sweep) -> submitit.Executor:
    """The submitit executor of the sweep's launcher; job files and logs go to <root>/.submitit/."""
    folder = sweep.root / ".submitit" / "%j"
    if sweep.launcher == "debug":
        return submitit.DebugExecutor(folder)
    if sweep.launcher == "local":
        local = submitit.LocalExecutor(folder)
        local.update_parameters(timeout_min=sweep.local.timeout_min)
        return local
    if shutil.which("sbatch") is None:
        raise SweepError("launcher=slurm: sbatch is not on PATH (no Slurm client here); valid "
                         "launchers here: local, debug")
    s = sweep.slurm
    executor = submitit.AutoExecutor(folder, cluster="slurm", slurm_max_num_timeout=s.max_num_timeout)
    params: dict[str, Any] = {
        "name": f"slidebench-{sweep.name}", "timeout_min": s.timeout_min,
        "cpus_per_task": s.cpus_per_task, "mem_gb": s.mem_gb,
        "slurm_array_parallelism": s.array_parallelism, "slurm_signal_delay_s": s.signal_delay_s}
    if s.partition:
        params["slurm_partition"] = s.partition
    if s.additional_parameters:
        params["slurm_additional_parameters"] = dict(s.additional_parameters)
    executor.update_parameters(**params)
    return executor


@dataclass
class TrackedRun:
    """A planned run as the sweep tracks it."""

    run: PlannedRun
    state: str                   # pending | running | attached | done | failed
    job: submitit.Job[Any] | None = None
    error: str = ""
    log: str = ""
    progress: int = 0
    skipped: bool = False        # already complete before this sweep started


def _last_line(path: Path) -> str:
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 4096))
            lines = f.read().split(b"\n")
    except FileNotFoundError:
        return ""
    return lines[-2].decode(errors="replace") if len(lines) >= 2 else ""


def read_progress(run: PlannedRun) -> int:
    """Iterations this job has done so far, from its metrics.jsonl (0 if it has not started)."""
    line = _last_line(run.path / "metrics.jsonl")
    try:
        last = json.loads(line)
    except json.JSONDecodeError:
        return 0
    phase = "pretrain" if run.kind == "pretrain" else "target"
    if last.get("phase") == phase:
        return min(run.total, int(last.get("iteration", 0)))
    return run.total if phase == "pretrain" else 0


def _describe(err: BaseException) -> str:
    """One line for a failed job: the exception line of its traceback."""
    text = str(err)
    if isinstance(err, submitit.core.utils.FailedJobError) and "-" * 22 in text:
        trace = text.split("-" * 22)[1]
        lines = [line for line in trace.splitlines() if line.strip()]
        return lines[-1].strip() if lines else text.splitlines()[0]
    if isinstance(err, submitit.core.utils.UncompletedJobError):
        # The first line names the job; why it ended (killed, timed out: its state) comes later.
        lines = [line.strip() for line in text.splitlines() if line.strip()]
        if not lines:
            return type(err).__name__
        why = [line for line in lines[1:] if "state:" in line or "has not produced" in line]
        return " ".join(lines[:1] + why[:1])
    return f"{type(err).__name__}: {text.splitlines()[0] if text else ''}"


def _fmt_seconds(seconds: float) -> str:
    seconds = int(seconds)
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    return f"{seconds // 60}m{seconds % 60:02d}s"


class Status:
    """The live status: counts, iterations done, ETA; a tqdm bar on a terminal, lines otherwise."""

    def __init__(self, tasks: list[TrackedRun], stream: TextIO, every_s: float = 30.0) -> None:
        self.tasks, self.stream, self.every_s = tasks, stream, every_s
        self.started = time.time()
        self.at_start = sum(t.progress for t in tasks)
        self.last_line = 0.0
        self.bar: tqdm | None = None
        if stream.isatty():
            self.bar = tqdm(total=max(self.total(), 1), initial=self.at_start, file=stream, unit="it",
                            dynamic_ncols=True, bar_format="{desc} {bar} {percentage:3.0f}% {elapsed}")

    def counts(self) -> dict[str, int]:
        out = {"done": 0, "running": 0, "failed": 0, "pending": 0}
        for t in self.tasks:
            out["running" if t.state == "attached" else t.state] += 1
        return out

    def done(self) -> int:
        return sum(t.progress for t in self.tasks)

    def total(self) -> int:
        """Iterations of the whole sweep (a failed job counts as far as it got)."""
        return sum(t.run.total if t.state != "failed" else t.progress for t in self.tasks)

    def eta(self) -> str:
        """Iterations left over the rate of this sweep so far (runs done before it do not count)."""
        done, total = self.done(), self.total()
        rate = (done - self.at_start) / max(time.time() - self.started, 1e-9)
        if done >= total:
            return "0m00s"
        return _fmt_seconds((total - done) / rate) if rate > 0 else "?"

    def line(self) -> str:
        c = self.counts()
        return (f"{c['done']}/{len(self.tasks)} done, {c['running']} running, {c['failed']} failed, "
                f"{c['pending']} pending")

    def update(self, force: bool = False) -> None:
        if self.bar is not None:
            self.bar.total = max(self.total(), 1)
            self.bar.n = self.done()
            self.bar.set_description_str(f"{self.line()}, ETA {self.eta()}", refresh=False)
            self.bar.refresh()
        elif force or time.time() - self.last_line >= self.every_s:
            self.last_line = time.time()
            self.event(f"[sweep] {self.line()}, {100 * self.done() / max(self.total(), 1):.0f}% of "
                       f"iterations, elapsed {_fmt_seconds(time.time() - self.started)}, ETA {self.eta()}")

    def event(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def __enter__(self) -> Status:
        self.update(force=True)
        return self

    def __exit__(self, *exc: object) -> None:
        self.update(force=True)
        if self.bar is not None:
            self.bar.close()


def _initial(run: PlannedRun, state: str) -> TrackedRun:
    task = TrackedRun(run, {"complete": "done", "not needed": "done", "running": "attached"}.get(
        state, "pending"))
    task.skipped = task.state == "done"
    task.progress = run.total if task.state == "done" else read_progress(run)
    return task


def _finish(task: TrackedRun, status: Status, err: BaseException | None) -> None:
    if err is None and results.status(task.run.path) != "complete":
        err = RuntimeError(f"the job ended but {task.run.path}/status.json is not complete")
    if err is None:
        task.state, task.progress = "done", task.run.total
        seconds = results.status_info(task.run.path).get("seconds")
        status.event(f"done     {task.run.name}" + (f" ({seconds} s)" if seconds is not None else ""))
        return
    task.state, task.error = "failed", _describe(err)
    if task.job is not None and not isinstance(task.job, submitit.DebugJob):
        task.log = str(task.job.paths.stderr)
    status.event(f"FAILED   {task.run.name}: {task.error}\n         log: {task.log or 'above (in-process)'}")


def _poll(tasks: list[TrackedRun], status: Status, debug: bool) -> None:
    by_run = {id(t.run): t for t in tasks}
    for task in tasks:
        if task.state == "running" and task.job is not None:
            # debug: exception() runs the job here (DebugJob.done() would open pdb on an error)
            if debug or task.job.done():
                _finish(task, status, task.job.exception())
            else:
                task.progress = max(task.progress, read_progress(task.run))
        elif task.state == "attached":
            if results.is_locked(task.run.path):
                task.progress = max(task.progress, read_progress(task.run))
            elif results.status(task.run.path) == "complete":
                task.state, task.progress = "done", task.run.total
                status.event(f"done     {task.run.name} (finished by an earlier sweep's job)")
            else:
                task.state = "pending"
        elif task.state == "pending" and task.run.needs is not None:
            need = by_run[id(task.run.needs)]
            if need.state == "failed":
                task.state = "failed"
                task.error = f"its pre-training {need.run.name} failed"
                status.event(f"FAILED   {task.run.name}: {task.error}")


def _ready(tasks: list[TrackedRun]) -> list[TrackedRun]:
    by_run = {id(t.run): t for t in tasks}
    return [t for t in tasks if t.state == "pending"
            and (t.run.needs is None or by_run[id(t.run.needs)].state == "done")]


def _submit(executor: submitit.Executor, ready: Sequence[TrackedRun], array: bool) -> None:
    jobs_of = [RunJob(t.run.to_run_config(), t.run.imports) for t in ready]
    if array and len(ready) > 1:
        with executor.batch():
            jobs = [executor.submit(job) for job in jobs_of]
    else:
        jobs = [executor.submit(job) for job in jobs_of]
    for task, job in zip(ready, jobs, strict=True):
        task.job, task.state = job, "running"


@contextmanager
def _interruptible() -> Iterator[None]:
    """Ctrl-C and a plain `kill` both stop the sweep and cancel its running jobs.

    A process started in the background by a script (`nohup ... &`) ignores SIGINT, and its
    children inherit that: neither Ctrl-C's signal nor submitit's cancel (SIGINT to each local
    job) reached anything. With a handler installed here the children start with the default
    disposition again, and SIGTERM to the sweep becomes the same interrupt.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(_signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt

    previous = (signal.signal(signal.SIGINT, signal.default_int_handler),
                signal.signal(signal.SIGTERM, interrupt))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous[0])
        signal.signal(signal.SIGTERM, previous[1])


def execute(sweep: Sweep, plan: list[PlannedRun], stream: TextIO | None = None,
            poll_s: float | None = None) -> list[TrackedRun]:
    """Run every job of the plan that is not complete yet; returns the tasks with their outcome.

    Progress and failures are written to `stream` (default stdout) as they happen.
    """
    stream = stream or sys.stdout

    def say(text: str) -> None:
        print(text, file=stream, flush=True)

    check_conflicts(plan)
    executor = make_executor(sweep)
    for var in THREAD_VARS:      # inherited by local and Slurm jobs: one thread per run
        os.environ.setdefault(var, "1")
    debug = sweep.launcher == "debug"
    slots = {"debug": 1, "local": sweep.local.max_parallel or cores(), "slurm": sys.maxsize}
    capacity = slots[sweep.launcher]
    poll_s = poll_s if poll_s is not None else {"debug": 0.0, "local": 1.0, "slurm": 5.0}[sweep.launcher]
    states = plan_states(plan)
    tasks = [_initial(run, states[id(run)]) for run in plan]
    skipped = sum(t.skipped for t in tasks)
    if skipped:
        say(f"[sweep] {skipped} of {len(tasks)} jobs already complete: skipped")
    attached = sum(t.state == "attached" for t in tasks)
    if attached:
        say(f"[sweep] {attached} jobs are being run by another process (an earlier sweep's job): "
            "waiting for them")
    try:
        with _interruptible(), Status(tasks, stream) as status:
            while True:
                _poll(tasks, status, debug)
                busy = sum(t.state in ("running", "attached") for t in tasks)
                ready = _ready(tasks)[:max(0, capacity - busy)]
                if ready:
                    _submit(executor, ready, array=sweep.launcher == "slurm")
                    if debug:
                        status.event(f"start    {ready[0].run.name}")
                if not any(t.state in ("pending", "running", "attached") for t in tasks):
                    break
                status.update()
                if not ready:
                    time.sleep(poll_s)
    except KeyboardInterrupt:
        live = [t for t in tasks if t.state == "running" and t.job is not None and not debug]
        for t in live:
            t.job.cancel(check=False)  # type: ignore[union-attr]
        say(f"[sweep] interrupted: cancelled {len(live)} running jobs; the same command resumes them "
            "from their checkpoints")
        raise
    return tasks
