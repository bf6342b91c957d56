"""The data the figures read: the results contract, the expected run grid, the oracle table, compute.

Everything here reads a results root, one scale's folder such as results/mini (never trains, never
imports `slidebench.methods`). The one data shape is the long DataFrame of
`slidebench.results.load(root)`: columns `results.RESULT_COLUMNS` (the figures read `COLUMNS`, all
of them but `episodes`), one row per evaluation point of one run, a run being identified by
`RUN_KEYS`. Runs live in `<root>/<sweep>/<method>/<task>/<variant>/seed<k>/` (eval.csv,
status.json, config.yaml).

The runs a figure expects are the grid of its sweep file (sweeps/<sweep>.yaml), read by the sweep
runner's own parser (`slidebench.sweep.spec.load_sweep`), so methods, tasks, seeds and variant
names (= results folders) are the ones the sweep writes; `METHODS`, `TARGETS`, `SEEDS`,
`ABLATIONS` and `ABLATION_TASK` are the checkout's sweep files' grids.

A run that the expected grid names but the results lack (or hold unfinished) is never silently
dropped: `check_runs` names it, and `complete_runs` raises `MissingRunsError` naming them in a few
lines (`missing_lines`), or, with `allow_missing=True`, warns with the same lines and lets the
figure mark them as missing. Results holding no run of a figure's sweeps at all are
`NoResultsError`, one line saying how to make them.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from slidebench import results
from slidebench.envs.version import env_fingerprint
from slidebench.sweep import spec

RUN_KEYS = results.RUN_KEYS
COLUMNS = tuple(c for c in results.RESULT_COLUMNS if c != "episodes")
"""The columns of the results contract (`results.RESULT_COLUMNS`) that the figures read: all but
`episodes`, which no figure uses (so frames built for the figures, tests/synthetic_results.py,
may leave it out). `check_columns` asks for these."""

METHOD_LABELS = {"slide": "SLIDE (ours)", "sac": "SAC", "hrl": "HRL", "diayn": "DIAYN", "dads": "DADS",
                 "uniform": "Uniform"}

COMPARISON = "comparison"                                             # Fig. 6's sweep
ABLATION_SWEEPS = ("ablation_terms", "ablation_skills", "ablation_entropy")   # Fig. 7's, a panel each
SWEEPS = (COMPARISON, *ABLATION_SWEEPS)
DEFAULT_VARIANT = spec.DEFAULT_VARIANT
ORACLE_FILE = "oracle.csv"
DEFAULT_RESULTS = Path("results/mini")   # the figures' default: where the scale=mini sweeps write


def read_sweep(sweep: str, sweeps_dir: str | Path | None = None) -> spec.Sweep:
    """One of the figures' sweeps (`SWEEPS`) as the sweep runner reads it: `sweeps_dir/<sweep>.yaml`
    where that file exists, else the checkout's sweeps/<sweep>.yaml.

    Parsed and checked by `slidebench.sweep.spec.load_sweep` (a malformed file is its SweepError),
    except that method, task and scale names are not checked against the registry, which would
    import slidebench.methods. Command-line grid overrides given to the sweep (`seeds=[0]`) are
    not seen: the figures then name the seeds that were not run.
    """
    if sweep not in SWEEPS:
        raise ValueError(f"unknown sweep {sweep!r}; known: {', '.join(SWEEPS)}")
    path = Path(sweeps_dir) / f"{sweep}.yaml" if sweeps_dir is not None else None
    if path is None or not path.is_file():
        path = spec.sweeps_dir() / f"{sweep}.yaml"
    return spec.load_sweep(path, methods=None, tasks=None, scales=None)


def _only(values: Iterable[str], what: str) -> str:
    distinct = list(dict.fromkeys(values))
    if len(distinct) != 1:
        raise spec.SweepError(f"the figures expect one {what}, the sweep files give {distinct}")
    return distinct[0]


_CHECKOUT = {s: read_sweep(s) for s in SWEEPS}
METHODS = _CHECKOUT[COMPARISON].methods          # legend and colour order (SLIDE first)
TARGETS = _CHECKOUT[COMPARISON].tasks
SEEDS = _CHECKOUT[COMPARISON].seeds              # the paper: "the evaluation across 5 runs"
ABLATIONS: dict[str, tuple[str, ...]] = {s: tuple(_CHECKOUT[s].variants) for s in ABLATION_SWEEPS}
ABLATION_TASK = _only((t for s in ABLATION_SWEEPS for t in _CHECKOUT[s].tasks),
                      "target task of the ablations")   # the paper's ablations are all on PushEnv-A


def is_default_results(root: str | Path) -> bool:
    """`root` is the default results/mini (relative to the working directory, however spelled)."""
    return Path(root).resolve() == DEFAULT_RESULTS.resolve()


def sweep_hint(sweeps: Sequence[str]) -> str:
    """The command that makes the sweeps' runs (it skips the runs already complete, so it also
    finishes a sweep), for error messages. Where it writes (its results_dir= and scale=) is the
    sweep runner's to say, so it is not repeated here."""
    if len(sweeps) == 1:
        return f"`python -m slidebench.sweep sweeps/{sweeps[0]}.yaml`"
    return f"`python -m slidebench.sweep sweeps/SWEEP.yaml` for SWEEP in {', '.join(sweeps)}"


class MissingRunsError(ValueError):
    """Runs the expected grid names are absent or unfinished in the results; the message names
    them in a few lines (`missing_lines`) and says how to finish them."""

    def __init__(self, missing: Sequence[MissingRun], expected: pd.DataFrame,
                 root: str | Path | None = None) -> None:
        self.missing = list(missing)
        where = f" in {root}" if root is not None else ""
        lines = "\n  ".join(missing_lines(self.missing, expected))
        sweeps = list(dict.fromkeys(m.sweep for m in self.missing))
        super().__init__(f"{len(self.missing)} of {len(expected)} expected runs missing or unfinished"
                         f"{where}:\n  {lines}\n(finish them with {sweep_hint(sweeps)}; or pass "
                         "--allow-missing to draw them as missing)")


def no_results(sweeps: Sequence[str], root: str | Path | None = None) -> str:
    """One line: the results hold no run of `sweeps`, and the command that makes them."""
    where = f" in {root}" if root is not None else ""
    return f"no results of {', '.join(sweeps)}{where} (make them with {sweep_hint(sweeps)})"


class NoResultsError(ValueError):
    """The results hold no run of any sweep a figure reads: nothing to draw (`no_results`)."""

    def __init__(self, sweeps: Sequence[str], root: str | Path | None = None) -> None:
        self.sweeps = list(sweeps)
        super().__init__(no_results(self.sweeps, root))


def sweeps_with_results(frame: pd.DataFrame, sweeps: Sequence[str],
                        root: str | Path | None = None) -> list[str]:
    """Those of `sweeps` with at least one run in the frame (finished or not), in their order;
    NoResultsError when none has."""
    present = set(frame["sweep"])
    found = [s for s in sweeps if s in present]
    if not found:
        raise NoResultsError(sweeps, root)
    return found


@dataclass(frozen=True)
class MissingRun:
    """One expected run the results lack: its identity and why (absent, or its status state)."""

    sweep: str
    method: str
    task: str
    variant: str
    seed: int
    reason: str

    @property
    def name(self) -> str:
        """The run's path under results/: `<sweep>/<method>/<task>/<variant>/seed<k>`."""
        return f"{self.sweep}/{self.method}/{self.task}/{self.variant}/seed{self.seed}"

    def __str__(self) -> str:
        return f"{self.name} ({self.reason})"


# ---------------------------------------------------------------------------------------------
# Loading


def load_results(root: str | Path) -> pd.DataFrame:
    """`slidebench.results.load(root)`, checked against the columns the figures read."""
    return check_columns(results.load(Path(root)))


def check_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """The frame itself if it carries every contract column, else a ValueError naming the lacking."""
    lacking = [c for c in COLUMNS if c not in frame.columns]
    if lacking:
        raise ValueError(f"results frame lacks column(s) {', '.join(lacking)}; has "
                         f"{', '.join(map(str, frame.columns))}")
    return frame


# ---------------------------------------------------------------------------------------------
# The expected grid


def expected_grid(sweep: str, sweeps_dir: str | Path | None = None) -> pd.DataFrame:
    """The runs of `sweep` (RUN_KEYS columns): the grid of its sweep file (`read_sweep`), every
    method, task, variant and seed, in the sweep file's order."""
    grid = read_sweep(sweep, sweeps_dir)
    rows = [(sweep, m, t, v, k) for m in grid.methods for t in grid.tasks for v in grid.variants
            for k in grid.seeds]
    return pd.DataFrame(rows, columns=list(RUN_KEYS))


# ---------------------------------------------------------------------------------------------
# Completeness


def run_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per run present in the results: RUN_KEYS, its status state and its evaluation count."""
    if frame.empty:
        return pd.DataFrame(columns=[*RUN_KEYS, "status", "evaluations"])
    grouped = frame.groupby(list(RUN_KEYS), sort=False, dropna=False)
    table = grouped.agg(status=("status", "last"), evaluations=("average_return", "count")).reset_index()
    return table


def check_runs(frame: pd.DataFrame, expected: pd.DataFrame) -> list[MissingRun]:
    """Every expected run the frame lacks, holds unfinished (status other than complete), holds
    without a single evaluation, or holds with fewer evaluations than the most any complete run
    of its sweep has (a run cut short, or made with a smaller budget than its sweep's, whose
    "final" return would come from earlier in training), in the expected grid's order."""
    present = {tuple(r[:5]): (r[5], r[6]) for r in run_table(frame).itertuples(index=False)}
    most: dict[str, int] = {}
    for (sweep, *_), (state, count) in present.items():
        if state == "complete":
            most[sweep] = max(most.get(sweep, 0), int(count))
    missing = []
    for run in expected[list(RUN_KEYS)].itertuples(index=False):
        key = (run.sweep, run.method, run.task, run.variant, int(run.seed))
        found = present.get(key)
        if found is None:
            reason = "no results"
        elif found[0] != "complete":
            reason = f"status {found[0]!r}"
        elif found[1] == 0:
            reason = "no evaluations"
        elif found[1] < most[run.sweep]:
            reason = f"{found[1]} evaluations where other runs of the sweep have {most[run.sweep]}"
        else:
            continue
        missing.append(MissingRun(*key, reason=reason))
    return missing


def complete_runs(frame: pd.DataFrame, expected: pd.DataFrame, *, allow_missing: bool = False,
                  root: str | Path | None = None) -> tuple[pd.DataFrame, list[MissingRun]]:
    """The frame's rows of the expected runs that are complete, and the list of missing ones.

    A missing run raises MissingRunsError naming it; with `allow_missing` it is only warned about
    (the same list), and the caller draws it as missing.
    """
    missing = check_runs(frame, expected)
    if missing and not allow_missing:
        raise MissingRunsError(missing, expected, root)
    if missing:
        warnings.warn(str(MissingRunsError(missing, expected, root)).split("\n(")[0], stacklevel=2)
    keys = expected[list(RUN_KEYS)].copy()
    keys["seed"] = keys["seed"].astype(int)
    keys = keys.drop_duplicates()
    rows = frame.copy()
    rows["seed"] = rows["seed"].astype(int)
    rows = rows.merge(keys, on=list(RUN_KEYS), how="inner")
    bad = {(m.sweep, m.method, m.task, m.variant, m.seed) for m in missing}
    if bad:
        rows = rows[[tuple(r) not in bad for r in rows[list(RUN_KEYS)].itertuples(index=False)]]
    return rows.reset_index(drop=True), missing


def missing_lines(missing: Sequence[MissingRun], expected: pd.DataFrame) -> list[str]:
    """The missing runs in few lines: a sweep lacking every run is one line, otherwise one line per
    (method, task, variant) with its seeds and reasons. For errors, warnings and reports."""
    lines = []
    by_sweep: dict[str, list[MissingRun]] = {}
    for m in missing:
        by_sweep.setdefault(m.sweep, []).append(m)
    for sweep, runs in by_sweep.items():
        wanted = int((expected["sweep"] == sweep).sum())
        if len(runs) >= wanted and all(r.reason == "no results" for r in runs):
            lines.append(f"{sweep}: not run (all {wanted} runs missing)")
            continue
        groups: dict[tuple[str, str, str], list[MissingRun]] = {}
        for r in runs:
            groups.setdefault((r.method, r.task, r.variant), []).append(r)
        for (method, task, variant), rs in groups.items():
            reasons = ", ".join(sorted({r.reason for r in rs}))
            seeds = ",".join(str(r.seed) for r in rs)
            seeds = seeds if len(rs) == 1 else f"{{{seeds}}}"
            lines.append(f"{sweep}/{method}/{task}/{variant}/seed{seeds} ({reasons})")
    return lines


def missing_summary(missing: Iterable[MissingRun]) -> dict[tuple[str, str, str], list[int]]:
    """Missing seeds grouped by (method, task, variant): how the figures annotate what is absent."""
    out: dict[tuple[str, str, str], list[int]] = {}
    for m in missing:
        out.setdefault((m.method, m.task, m.variant), []).append(m.seed)
    return out


# ---------------------------------------------------------------------------------------------
# Oracle table and compute


def oracle_is_stale(table: pd.DataFrame) -> bool:
    """The oracle table was computed from other env code or specs than the checkout's."""
    if "fingerprint" not in table.columns:
        return False
    return bool((table["fingerprint"].astype(str) != env_fingerprint()).any())


def oracle_path(root: str | Path) -> Path:
    """Where a results root's oracle table is: root/oracle.csv, or else the nearest one above it.
    A scale's folder (results/mini) shares the table of its results tree (results/oracle.csv): the
    oracle is a property of the tasks, not of a budget. Without any: root/oracle.csv."""
    root = Path(root)
    for folder in (root, *root.resolve().parents):
        if (folder / ORACLE_FILE).is_file():
            return folder / ORACLE_FILE
    return root / ORACLE_FILE


def read_oracle(root: str | Path) -> pd.DataFrame | None:
    """The oracle table of `root` (`oracle_path`: task, episodes, seed, oracle_return, oracle_std,
    random_return, random_std, fingerprint) indexed by task, or None when it has not been computed
    (`python -m slidebench.figures oracle`). Warns when it was computed from other env code or
    specs."""
    path = oracle_path(root)
    if not path.is_file():
        return None
    table = pd.read_csv(path, dtype={"fingerprint": str}).set_index("task")
    if oracle_is_stale(table):
        warnings.warn(f"{path} was computed from other env code or task specs than this checkout's "
                      "(fingerprint differs): refresh it with `python -m slidebench.figures oracle`",
                      stacklevel=2)
    return table


def require_oracle(root: str | Path) -> pd.DataFrame:
    """The oracle table, or a clear error saying how to compute it."""
    table = read_oracle(root)
    if table is None:
        raise FileNotFoundError(f"{oracle_path(root)} is missing: compute it with "
                                f"`python -m slidebench.figures oracle --results {root}`")
    return table


def check_oracle_for(figure: str, oracle: pd.DataFrame | None, allow_missing: bool) -> None:
    """A figure drawn without the oracle table loses its reference: an error saying how to make
    it, or with `allow_missing` a warning."""
    if oracle is not None:
        return
    if not allow_missing:
        raise FileNotFoundError(f"no oracle table (results/{ORACLE_FILE}): run "
                                "`python -m slidebench.figures oracle` first")
    warnings.warn(f"no oracle table: {figure} drawn without the oracle reference", stacklevel=3)


def compute_used(root: str | Path) -> pd.DataFrame:
    """Per sweep, job kind ("run", or "pretrain" for a shared pre-training job, which sits under
    the family's name) and budget: the number of jobs, how many are complete and the summed
    `seconds` of their status.json, read from the run directories directly (the loaded frame
    carries neither). Each pre-training is counted once, in its own job."""
    rows = []
    root = Path(root)
    for status_path in sorted(root.glob("*/*/*/*/seed*/status.json")):
        run_dir = status_path.parent
        sweep = run_dir.relative_to(root).parts[0]
        try:
            status = json.loads(status_path.read_text())
        except (OSError, json.JSONDecodeError):
            status = {"state": "unreadable"}
        config: Mapping[str, Any] = {}
        config_path = run_dir / "config.yaml"
        if config_path.is_file():
            config = yaml.safe_load(config_path.read_text()) or {}
        budget = config.get("budget") or {}
        pretrain = bool(config.get("pretrain_only", "-" not in run_dir.parent.parent.name))
        rows.append({"sweep": sweep, "kind": "pretrain" if pretrain else "run",
                     "state": status.get("state", "unknown"),
                     "seconds": float(status.get("seconds") or 0.0),
                     "budget": json.dumps(dict(budget), sort_keys=True)})
    columns = ["sweep", "kind", "budget", "runs", "complete", "seconds"]
    if not rows:
        return pd.DataFrame(columns=columns)
    table = pd.DataFrame(rows)
    table["complete"] = table["state"] == "complete"
    out = table.groupby(["sweep", "kind", "budget"], sort=True).agg(
        runs=("state", "size"), complete=("complete", "sum"), seconds=("seconds", "sum")).reset_index()
    return out[columns]
