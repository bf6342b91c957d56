"""Sweeps: a grid of runs from a file in sweeps/, launched through submitit, resumable.

    python -m slidebench.sweep sweeps/ablation_skills.yaml scale=smoke launcher=local
    python -m slidebench.sweep sweeps/comparison.yaml --dry-run

A sweep file (YAML):

    description: what the sweep is for
    methods: [slide, sac]                  # registered methods (slidebench/methods/)
    tasks: [PushEnv-A, TidyEnv-B]          # target tasks
    seeds: [0, 1, 2, 3, 4]
    axes:                                  # optional; the variants are the product of the axes
      skills:                              #   axis name
        K1: [method.n_skills=1]            #   variant name: run-config overrides (hydra syntax)
        K4: [method.n_skills=4]
    overrides: [method.sac.lr=0.001]       # optional; for every run, before the variant's
    defaults:                              # optional; the command line wins
      scale: paper                         #   smoke | mini | paper (slidebench/conf/scale)
      launcher: local                      #   local | slurm | debug
      results_dir: results
      local: {max_parallel: 0}             #   see LocalSettings
      slurm: {partition: null, timeout_min: 1440, cpus_per_task: 1, mem_gb: 4}   # SlurmSettings

No axes means one variant, "default". Command-line words are `key=value`: the sweep keys
(methods, tasks, seeds, variants, scale, launcher, results_dir, local.*, slurm.*, YAML values such
as `seeds=[0]`), and any other key is a run-config override for every run, applied last
(`budget.target_iters=1000`). The results land in
`<results_dir>/<scale>/<sweep file name>/<method>/<task>/<variant>/seed<k>/` (see
slidebench/results.py): each scale has its own folder, so a sweep file's runs at two scales never
share a run directory.
"""

import importlib
from typing import TYPE_CHECKING, Any

from slidebench.sweep.spec import Sweep, SweepError, load_sweep

if TYPE_CHECKING:
    from slidebench.sweep.launch import RunJob, TrackedRun, execute
    from slidebench.sweep.plan import PlannedRun, build_plan, plan_table

_RUNNER = {"RunJob": "launch", "TrackedRun": "launch", "execute": "launch", "PlannedRun": "plan",
           "build_plan": "plan", "plan_table": "plan"}


def __getattr__(name: str) -> Any:
    """The runner's names, imported on first use: they pull in hydra, torch and the methods, which
    reading a sweep file (`slidebench.sweep.spec`, as the figures do) does not need."""
    if name in _RUNNER:
        return getattr(importlib.import_module(f"slidebench.sweep.{_RUNNER[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["PlannedRun", "RunJob", "Sweep", "SweepError", "TrackedRun", "build_plan", "execute",
           "load_sweep", "plan_table"]
