"""A sweep file plus command-line overrides -> one checked `Sweep` (no compute, no hydra yet).

The file format is documented in `slidebench/sweep/__init__.py`. Everything here is about catching
bad input early: every unknown key, unknown method or task, malformed seed, variant name or
override raises one `SweepError` that names it and lists the valid choices.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from slidebench.config import FOLDER_NAME, UniqueKeyLoader, build, check_keys

LAUNCHERS = ("local", "slurm", "debug")
FILE_KEYS = ("description", "methods", "tasks", "seeds", "axes", "overrides", "defaults")
DEFAULT_KEYS = ("scale", "launcher", "results_dir", "local", "slurm")
GRID_KEYS = ("methods", "tasks", "seeds", "variants")
DEFAULT_VARIANT = "default"
"""The one variant (and results folder) of a sweep without axes."""
# Run-config keys the sweep sets itself; overriding them would break the results layout.
RESERVED = {"task": "tasks=[...]", "seed": "seeds=[...]", "method": "methods=[...]",
            "run_dir": "results_dir=PATH", "results_dir": "results_dir=PATH",
            "pretrained": None, "pretrain_only": None, "progress": None, "scale": "scale=NAME"}


_MAY_BE_ZERO = ("max_parallel", "max_num_timeout", "signal_delay_s", "mem_gb")
"""Launcher settings for which 0 means something (one run per core, no requeue, no warning
time, all of a node's memory)."""


class SweepError(ValueError):
    """Bad sweep input: the message names the offending key or value and the valid choices."""


def _check_counts(section: str, settings: Any) -> None:
    """SweepError unless every number of a launcher's settings is at least 1 (0 where allowed)."""
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if not isinstance(value, int | float) or isinstance(value, bool):
            continue
        lowest = 0 if f.name in _MAY_BE_ZERO else 1
        if value < lowest:
            raise SweepError(f"{section}.{f.name}: got {value}, expected "
                             f"{'a non-negative number' if lowest == 0 else 'at least 1'}")


@dataclass(frozen=True)
class LocalSettings:
    """launcher=local: submitit's LocalExecutor on this machine."""

    max_parallel: int = 0
    """Runs at once; 0: one per CPU core available to this process."""
    timeout_min: int = 30 * 24 * 60
    """Per-run wall-clock limit (submitit's local default is 2 minutes, far too short)."""

    def __post_init__(self) -> None:
        _check_counts("local", self)


@dataclass(frozen=True)
class SlurmSettings:
    """launcher=slurm: submitit's Slurm executor (one job array per batch of ready runs)."""

    partition: str | None = None
    """Slurm partition; None: the cluster's default partition."""
    timeout_min: int = 24 * 60
    """Time limit per job; a run that hits it checkpoints, is requeued and resumes."""
    cpus_per_task: int = 1
    """CPUs per run (torch uses one thread per run)."""
    mem_gb: float = 4.0
    """Memory per run (a paper-scale replay buffer of 1M transitions needs about 1 GB)."""
    array_parallelism: int = 256
    """Most tasks of one job array running at once."""
    max_num_timeout: int = 30
    """Requeues after a timeout before the run is given up (preemptions do not count)."""
    signal_delay_s: int = 120
    """Seconds before the time limit at which Slurm signals the job to checkpoint and requeue."""
    additional_parameters: dict[str, Any] = field(default_factory=dict)
    """Passed to sbatch as is, e.g. {qos: high, account: lab}."""

    def __post_init__(self) -> None:
        _check_counts("slurm", self)
        if self.signal_delay_s >= 60 * self.timeout_min:
            raise SweepError(f"slurm.signal_delay_s: got {self.signal_delay_s}, expected less than "
                             f"the time limit (slurm.timeout_min={self.timeout_min} min): the "
                             "requeue signal would come before the run could start")


@dataclass(frozen=True)
class Sweep:
    """A checked sweep: the grid, the shared overrides and how to launch it."""

    name: str
    source: Path
    description: str
    methods: tuple[str, ...]
    tasks: tuple[str, ...]
    seeds: tuple[int, ...]
    variants: dict[str, tuple[str, ...]]
    """Variant name -> the run-config overrides of that variant (product of the file's axes)."""
    overrides: tuple[str, ...]
    """The file's run-config overrides, for every run (applied before the variant's)."""
    cli_overrides: tuple[str, ...]
    """The command line's run-config overrides, for every run (applied last: they win)."""
    scale: str
    launcher: str
    results_dir: Path
    local: LocalSettings
    slurm: SlurmSettings

    @property
    def root(self) -> Path:
        """This sweep's results folder, results_dir/<scale>/<name>: runs of one sweep at two
        scales never share a directory (each scale's runs are complete or resume on their own)."""
        return self.results_dir / self.scale / self.name


def sweeps_dir() -> Path:
    """The top-level sweeps/ folder of the checkout."""
    return Path(__file__).resolve().parents[2] / "sweeps"


def _choices(values: Sequence[Any]) -> str:
    return ", ".join(str(v) for v in values)


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        known = sorted(str(p.relative_to(Path.cwd()) if p.is_relative_to(Path.cwd()) else p)
                       for p in sweeps_dir().glob("*.yaml"))
        raise SweepError(f"sweep file {str(path)!r} not found; the sweeps: {_choices(known)}")
    try:
        data = yaml.load(path.read_text(), Loader=UniqueKeyLoader)
    except yaml.YAMLError as err:
        raise SweepError(f"{path}: not valid YAML ({err})") from None
    try:
        check_keys(str(path), data, FILE_KEYS)
        check_keys(f"{path}: defaults", data.get("defaults") or {}, DEFAULT_KEYS)
    except ValueError as err:
        raise SweepError(str(err)) from None
    return dict(data)


def _string_list(where: str, value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list | tuple) or not value or not all(isinstance(v, str) for v in value):
        raise SweepError(f"{where}: expected a non-empty list of names, got {value!r}")
    if len(set(value)) != len(value):
        raise SweepError(f"{where}: names repeated in {value!r}")
    return tuple(value)


def _seeds(where: str, value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if (not isinstance(value, list | tuple) or not value
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)):
        raise SweepError(f"{where}: expected a non-empty list of non-negative integers, got {value!r}")
    if len(set(value)) != len(value):
        raise SweepError(f"{where}: seeds repeated in {value!r}")
    return tuple(value)


def check_override(where: str, override: Any) -> str:
    """One run-config override `key=value` (hydra syntax), not touching a key the sweep owns."""
    if not isinstance(override, str) or "=" not in override:
        raise SweepError(f"{where}: expected a run-config override 'key=value', got {override!r}")
    key = override.split("=", 1)[0].lstrip("+~").strip()
    if not key:
        raise SweepError(f"{where}: override {override!r} has no key")
    if key in RESERVED:
        hint = f"; use {RESERVED[key]}" if RESERVED[key] else ""
        raise SweepError(f"{where}: {key!r} is set by the sweep itself and cannot be overridden{hint}")
    return override


def _overrides(where: str, value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        raise SweepError(f"{where}: expected a list of 'key=value' overrides, got {value!r}")
    return tuple(check_override(f"{where}[{i}]", o) for i, o in enumerate(value))


def _variants(where: str, axes: Any) -> dict[str, tuple[str, ...]]:
    """The product of the axes: variant names joined with '-', overrides concatenated."""
    if not axes:
        return {DEFAULT_VARIANT: ()}
    if not isinstance(axes, dict):
        raise SweepError(f"{where}: expected a mapping axis -> {{variant: [overrides]}}, got {axes!r}")
    levels = []
    for axis, options in axes.items():
        if not isinstance(options, dict) or not options:
            raise SweepError(f"{where}.{axis}: expected a non-empty mapping variant -> [overrides], "
                             f"got {options!r}")
        for name in options:
            if not isinstance(name, str) or not FOLDER_NAME.match(name):
                raise SweepError(f"{where}.{axis}: variant name {name!r} must be letters, digits, "
                                 "'_' or '.', not starting with '.' (it names a results folder)")
        levels.append([(name, _overrides(f"{where}.{axis}.{name}", ov)) for name, ov in options.items()])
    return {"-".join(n for n, _ in combo): tuple(o for _, ov in combo for o in ov)
            for combo in itertools.product(*levels)}


def _settings(cls: type, where: str, base: Any, updates: Mapping[str, Any]) -> Any:
    if base is None:
        base = {}
    if not isinstance(base, dict):
        raise SweepError(f"{where}: expected a mapping, got {base!r}")
    try:
        return build(cls, {**base, **updates}, where)
    except SweepError:
        raise
    except ValueError as err:
        raise SweepError(str(err)) from None


def split_cli(args: Sequence[str]) -> tuple[dict[str, Any], tuple[str, ...]]:
    """Command-line `key=value` words -> (sweep-level settings, run-config overrides).

    Sweep keys (grid, scale, launcher, results_dir, local.*, slurm.*) take YAML values
    (`seeds=[0,1]`); every other word is a run-config override handed to hydra for every run.
    """
    sweep: dict[str, Any] = {}
    runs: list[str] = []
    for word in args:
        if "=" not in word:
            raise SweepError(f"command line: expected key=value, got {word!r} (sweep keys: "
                             f"{_choices((*GRID_KEYS, *DEFAULT_KEYS[:3], 'local.*', 'slurm.*'))})")
        key, value = word.split("=", 1)
        if key in GRID_KEYS or key in DEFAULT_KEYS[:3] or key.split(".")[0] in ("local", "slurm"):
            try:
                sweep[key] = yaml.safe_load(value) if value else None
            except yaml.YAMLError:
                raise SweepError(f"command line: {key}: cannot read the value {value!r}") from None
            if key in ("results_dir", "scale", "launcher") and sweep[key] is not None:
                sweep[key] = str(value)
        else:
            runs.append(check_override("command line", word))
    return sweep, tuple(runs)


def load_sweep(path: str | Path, args: Sequence[str] = (), *, methods: Sequence[str] | None,
               tasks: Sequence[str] | None, scales: Sequence[str] | None) -> Sweep:
    """Read and check a sweep file with command-line overrides (the latter win).

    `methods`, `tasks`, `scales`: the valid choices (registered methods, target tasks, scale
    configs); passed in so that this module stays free of torch and MuJoCo. None: those names are
    not checked (for readers of a sweep's grid, such as the figures, that do not run it).
    """
    path = Path(path)
    data = _read(path)
    cli, run_overrides = split_cli(args)
    defaults = dict(data.get("defaults") or {})
    nested: dict[str, dict[str, Any]] = {"local": {}, "slurm": {}}
    for key, value in cli.items():
        head, _, rest = key.partition(".")
        if head in nested and rest:
            nested[head][rest] = value
        elif head in nested:
            raise SweepError(f"command line: {key}: set one field, e.g. {key}.partition=...")
        elif key in DEFAULT_KEYS:
            defaults[key] = value
    grid = {k: cli.get(k, data.get(k)) for k in ("methods", "tasks", "seeds")}
    for key in ("methods", "tasks", "seeds"):
        if grid[key] is None:
            raise SweepError(f"{path}: the grid needs {key}: [...]")
    chosen_methods = _string_list("methods", grid["methods"])
    for m in chosen_methods:
        if methods is not None and m not in methods:
            raise SweepError(f"methods: unknown method {m!r}; valid: {_choices(sorted(methods))}")
    chosen_tasks = _string_list("tasks", grid["tasks"])
    for t in chosen_tasks:
        if tasks is not None and t not in tasks:
            raise SweepError(f"tasks: unknown target task {t!r}; valid: {_choices(tasks)}")
    seeds = _seeds("seeds", grid["seeds"])
    variants = _variants("axes", data.get("axes"))
    if "variants" in cli:
        wanted = _string_list("variants", cli["variants"])
        for v in wanted:
            if v not in variants:
                raise SweepError(f"variants: unknown variant {v!r}; valid: {_choices(list(variants))}")
        variants = {v: variants[v] for v in wanted}
    scale = defaults.get("scale", "paper")
    if scales is not None and scale not in scales:
        raise SweepError(f"scale: unknown scale {scale!r}; valid: {_choices(scales)}")
    launcher = defaults.get("launcher", "local")
    if launcher not in LAUNCHERS:
        raise SweepError(f"launcher: unknown launcher {launcher!r}; valid: {_choices(LAUNCHERS)}")
    results_dir = defaults.get("results_dir") or "results"
    if not isinstance(results_dir, str):
        raise SweepError(f"results_dir: expected a path, got {results_dir!r}")
    description = data.get("description") or ""
    if not isinstance(description, str):
        raise SweepError(f"{path}: description: expected a string, got {description!r}")
    return Sweep(
        name=path.stem, source=path, description=description.strip(),
        methods=chosen_methods, tasks=chosen_tasks, seeds=seeds, variants=variants,
        overrides=_overrides("overrides", data.get("overrides")), cli_overrides=run_overrides,
        scale=scale, launcher=launcher, results_dir=Path(results_dir),
        local=_settings(LocalSettings, "local", defaults.get("local"), nested["local"]),
        slurm=_settings(SlurmSettings, "slurm", defaults.get("slurm"), nested["slurm"]))
