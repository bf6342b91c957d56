"""A checked `Sweep` -> the runs to do: resolved run configs, shared pre-training jobs, disk state.

Every run config is composed by hydra from the same `slidebench.conf` as `python -m slidebench.run`
(method group, scale group, the file's overrides, the variant's, the command line's), then checked
by `slidebench.run.validate` and by building the method once per (method, variant, family), so a
bad key or value stops the sweep before any run starts.

Pre-training is a job of its own per (method, family, variant, seed) for methods that pre-train
(`pretrains = True` and budget.pretrain_iters > 0): within one variant, runs differ only in their
target task, and pre-training never sees the target, so every target run of that family and seed
loads the same skills.pt (`pretrained=`) instead of repeating it.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import pandas as pd
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from slidebench import methods, results
from slidebench.core import EnvInfo
from slidebench.envs.registry import family_of, make_env
from slidebench.envs.spec import targets
from slidebench.loop import env_info
from slidebench.run import validate
from slidebench.sweep.spec import GRID_KEYS, Sweep, SweepError


@dataclass
class PlannedRun:
    """One job of a sweep: a target-task run, or the shared pre-training of a family."""

    kind: Literal["pretrain", "run"]
    method: str
    task: str
    """The target task; for a pre-training job, the family (PushEnv, TidyEnv)."""
    variant: str
    seed: int
    cfg: dict[str, Any]
    """The resolved run config; `pretrained` is filled in from `needs` when the job starts."""
    needs: PlannedRun | None = None
    """The pre-training job whose skills.pt this run starts from."""
    imports: tuple[str, ...] = ()
    """Modules a worker imports first: they register methods defined outside slidebench."""

    @property
    def path(self) -> Path:
        return Path(self.cfg["run_dir"])

    @property
    def name(self) -> str:
        return f"{self.method}/{self.task}/{self.variant}/seed{self.seed}"

    @property
    def total(self) -> int:
        """Iterations this job runs (for progress and the ETA)."""
        budget = self.cfg["budget"]
        if self.kind == "pretrain":
            return int(budget["pretrain_iters"])
        return int(budget["target_iters"])

    def to_run_config(self) -> dict[str, Any]:
        """The config handed to `slidebench.run.run` (pretrained skills resolved)."""
        cfg = copy.deepcopy(self.cfg)
        if self.needs is not None:
            cfg["pretrained"] = str(self.needs.path / "skills.pt")
        return cfg


def group_options(group: str) -> list[str]:
    """The configs of a hydra group in slidebench/conf (e.g. the scales)."""
    with _hydra():
        return sorted(GlobalHydra.instance().config_loader().get_group_options(group))


class _hydra:
    """initialize_config_module, reentrant (a no-op when hydra is already initialised)."""

    def __enter__(self) -> None:
        self._owner = not GlobalHydra.instance().is_initialized()
        if self._owner:
            self._ctx = initialize_config_module("slidebench.conf", version_base=None)
            self._ctx.__enter__()

    def __exit__(self, *exc: object) -> None:
        if self._owner:
            self._ctx.__exit__(*exc)


def _compose(overrides: list[str]) -> dict[str, Any]:
    return OmegaConf.to_container(compose("run", overrides=overrides), resolve=True)  # type: ignore


def _one_line(err: BaseException) -> str:
    text = str(err)
    if err.__cause__ is not None and str(err.__cause__) not in text:
        text += f" ({err.__cause__})"
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


def _base_config(sweep: Sweep, method: str, variant: str) -> dict[str, Any]:
    """The composed config of one (method, variant), task and seed still to be set."""
    fixed = [f"method={method}", f"scale={sweep.scale}", "progress=false", "threads=1"]
    sourced = ([("the sweep file's overrides", o) for o in sweep.overrides]
               + [(f"variant {variant!r}", o) for o in sweep.variants[variant]]
               + [("the command line", o) for o in sweep.cli_overrides])
    try:
        return _compose(fixed + [o for _, o in sourced])
    except Exception as err:   # hydra and omegaconf raise several types; find the culprit
        whole = err
    for origin, override in sourced:
        try:
            _compose([*fixed, override])
        except Exception as err:
            hint = ""
            if origin == "the command line":
                hint = (f"; sweep keys: {', '.join(GRID_KEYS)}, scale, launcher, results_dir, "
                        "local.*, slurm.*")
            raise SweepError(f"{origin}: override {override!r} is not valid for method {method!r}: "
                             f"{_one_line(err)}{hint}") from None
    raise SweepError(f"method {method!r}, variant {variant!r}: {_one_line(whole)}")


def _check_method(cfg: Mapping[str, Any], info: EnvInfo, variant: str) -> None:
    """Build the method once, so that a bad method.* value fails now rather than mid-sweep."""
    try:
        methods.get(cfg["method"]["name"])(info, cfg["method"], cfg["seed"], cfg["device"])
    except Exception as err:
        raise SweepError(f"method {cfg['method']['name']!r}, variant {variant!r}: {_one_line(err)}"
                         ) from None


def _with(base: dict[str, Any], sweep: Sweep, method: str, task: str, seed: int, folder: str,
          variant: str, pretrain_only: bool) -> dict[str, Any]:
    cfg = copy.deepcopy(base)
    cfg.update(task=task, seed=seed, pretrained=None, pretrain_only=pretrain_only,
               results_dir=str(sweep.results_dir),
               run_dir=str(sweep.root / method / folder / variant / f"seed{seed}"))
    try:
        validate(cfg)
    except ValueError as err:
        raise SweepError(f"method {cfg['method']['name']!r}, variant {variant!r}, task {task!r}: "
                         f"{err}") from None
    return cfg


def build_plan(sweep: Sweep) -> list[PlannedRun]:
    """Every job of the sweep, checked, in launch order (seed by seed; pre-training first)."""
    registry = methods.methods()
    with _hydra():
        method_configs = GlobalHydra.instance().config_loader().get_group_options("method")
        for method in sweep.methods:
            if method not in method_configs:
                raise SweepError(f"methods: {method!r} is registered but has no config "
                                 f"slidebench/conf/method/{method}.yaml; configs: "
                                 f"{', '.join(sorted(method_configs))}")
        bases = {(m, v): _base_config(sweep, m, v) for m in sweep.methods for v in sweep.variants}
    for (method, variant), base in bases.items():
        if base["method"]["name"] != method:
            raise SweepError(f"methods: slidebench/conf/method/{method}.yaml (variant {variant!r}) sets "
                             f"name: {base['method']['name']!r}; it must be {method!r}")
    families = list(dict.fromkeys(family_of(t) for t in sweep.tasks))
    infos = {f: env_info(make_env(next(t for t in sweep.tasks if family_of(t) == f), seed=0))
             for f in families}
    pretrains, plain = [], []
    for (method, variant), base in bases.items():
        _with(base, sweep, method, sweep.tasks[0], sweep.seeds[0], sweep.tasks[0], variant, False)
        for family in families:
            _check_method(base, infos[family], variant)
        constructor = registry[method]
        module = constructor.__module__
        imports = () if module.startswith("slidebench.") else (module,)
        split = bool(getattr(constructor, "pretrains", False)) and base["budget"]["pretrain_iters"] > 0
        for seed in sweep.seeds:
            shared = {}
            if split:
                for family in families:
                    job = PlannedRun("pretrain", method, family, variant, seed,
                                     _with(base, sweep, method, next(iter(targets(family))), seed,
                                           family, variant, pretrain_only=True), imports=imports)
                    shared[family] = job
                    pretrains.append(job)
            for task in sweep.tasks:
                plain.append(PlannedRun("run", method, task, variant, seed,
                                        _with(base, sweep, method, task, seed, task, variant, False),
                                        needs=shared.get(family_of(task)), imports=imports))
    order = {seed: i for i, seed in enumerate(sweep.seeds)}
    return sorted(pretrains + plain, key=lambda r: (order[r.seed], r.kind != "pretrain"))


def disk_state(run: PlannedRun) -> str:
    """complete | running (another process holds it) | failed | partial | pending | conflict
    (`plan_states` adds "not needed" for pre-training)."""
    if results.config_differences(run.path, run.cfg) or results.env_differs(run.path, run.cfg):
        return "conflict"
    if results.is_complete(run.path, needs_skills=run.kind == "pretrain"):
        return "complete"
    state = results.status(run.path)
    if results.is_locked(run.path):
        return "running"
    if state == "failed":
        return "failed"
    if (run.path / "checkpoint.pt").is_file():
        return "partial"
    return "pending"


def plan_states(plan: list[PlannedRun]) -> dict[int, str]:
    """`disk_state` of every job by `id`, except that a pre-training job whose every dependent run
    is complete is "not needed": results/ in git keeps finished runs without the skills.pt they
    started from, so a fresh clone would otherwise redo every pre-training for nothing."""
    states = {id(run): disk_state(run) for run in plan}
    for job in plan:
        if job.kind == "pretrain" and states[id(job)] != "complete":
            dependents = [run for run in plan if run.needs is job]
            if dependents and all(states[id(run)] == "complete" for run in dependents):
                states[id(job)] = "not needed"
    return states


def check_conflicts(plan: list[PlannedRun]) -> None:
    """Refuse to mix configs in one run directory (e.g. a smoke sweep's results under a paper one),
    or to resume a partial run under other env code than it was made with."""
    for run in plan:
        diff = results.config_differences(run.path, run.cfg)
        if diff:
            raise SweepError(f"{results.conflict_message(run.path, diff)} use another "
                             "results_dir=PATH")
        changed = results.env_differs(run.path, run.cfg)
        if changed:
            raise SweepError(f"resume_across_env: {changed}")


def plan_table(plan: list[PlannedRun]) -> pd.DataFrame:
    """The dry-run table: one row per job, its state on disk and the pre-training job it needs.

    Its run directory is <sweep root>/<method>/<task>/<variant>/seed<seed>.
    """
    states = plan_states(plan)
    return pd.DataFrame([{"state": states[id(r)], "kind": r.kind, "method": r.method, "task": r.task,
                          "variant": r.variant, "seed": r.seed,
                          "needs": r.needs.name if r.needs is not None else "-",
                          "iterations": r.total} for r in plan])
