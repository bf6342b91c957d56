"""How long a sweep will take: its jobs priced by the measured cost of complete runs.

A job's cost per iteration is that of the complete runs of the same method and kind (pre-training
or target stage) under a results folder: status.json's seconds over the iterations of its budget,
so evaluations, start-up and compilation are included at the density those runs had (median over
runs). A job whose method and kind no run measured is priced at the slowest measured cost of its
kind, and named as assumed. The wall time on N slots follows the local launcher's schedule
(launch.execute): jobs start in plan order whenever a slot is free and the pre-training they need
is complete; a Slurm partition of N cores is N slots.
"""

from __future__ import annotations

import heapq
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from slidebench import results
from slidebench.sweep.plan import PlannedRun

Kind = tuple[str, str]      # (method, "pretrain" | "run")


@dataclass(frozen=True)
class Projection:
    """A sweep's projected cost: per-job seconds, and which (method, kind) were assumed."""

    seconds: list[float]
    assumed: list[Kind]

    @property
    def core_hours(self) -> float:
        return sum(self.seconds) / 3600


def measured_rates(root: str | Path) -> dict[Kind, float]:
    """(method, kind) -> seconds per iteration, from every complete run under `root`."""
    found: dict[Kind, list[float]] = {}
    for _, path in results.run_dirs(root):
        seconds = results.status_info(path).get("seconds")
        config = path / "config.yaml"
        if results.status(path) != "complete" or not isinstance(seconds, int | float) \
                or not config.is_file():
            continue
        cfg = yaml.safe_load(config.read_text()) or {}
        kind = "pretrain" if cfg.get("pretrain_only") else "run"
        iterations = int(cfg["budget"]["pretrain_iters" if kind == "pretrain" else "target_iters"])
        if iterations > 0:
            found.setdefault((str(cfg["method"]["name"]), kind), []).append(float(seconds) / iterations)
    return {k: statistics.median(v) for k, v in found.items()}


def price(plan: Sequence[PlannedRun], rates: Mapping[Kind, float]) -> Projection:
    """Each job's seconds at its own budget (ValueError when no run of its kind was measured)."""
    seconds: list[float] = []
    assumed: list[Kind] = []
    for run in plan:
        key = (run.method, run.kind)
        rate = rates.get(key)
        if rate is None:
            same_kind = [r for (_, kind), r in rates.items() if kind == run.kind]
            if not same_kind:
                raise ValueError(f"no complete {run.kind} run measured to price {run.name} with")
            rate = max(same_kind)
            if key not in assumed:
                assumed.append(key)
        seconds.append(rate * run.total)
    return Projection(seconds, assumed)


def makespan(plan: Sequence[PlannedRun], seconds: Sequence[float], slots: int) -> float:
    """Seconds until the last job ends on `slots` parallel slots (the launcher's schedule)."""
    if slots < 1:
        raise ValueError(f"slots must be at least 1, got {slots}")
    index = {id(run): i for i, run in enumerate(plan)}
    finish: dict[int, float] = {}
    pending = list(range(len(plan)))
    running: list[tuple[float, int]] = []
    now = 0.0
    while pending or running:
        ready = [i for i in pending
                 if plan[i].needs is None or index.get(id(plan[i].needs), -1) in finish]
        for i in ready[:slots - len(running)]:
            pending.remove(i)
            heapq.heappush(running, (now + seconds[i], i))
        if not running:
            raise ValueError("a job needs a pre-training job that is not in the plan")
        now, done = heapq.heappop(running)
        finish[done] = now
    return now
