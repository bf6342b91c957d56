"""`python -m slidebench.sweep SWEEP.yaml [--dry-run [--rates RESULTS [--slots N]]] [key=value ...]`
(see slidebench/sweep/__init__.py).

Exit status: 0 every run complete, 1 some run failed (the others were finished), 2 bad input
(nothing was run).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from slidebench import methods, results
from slidebench.envs.spec import targets
from slidebench.sweep import projection
from slidebench.sweep.launch import cores, execute
from slidebench.sweep.plan import PlannedRun, build_plan, check_conflicts, group_options, plan_table
from slidebench.sweep.spec import Sweep, SweepError, load_sweep


def prepare(path: str, words: Sequence[str]) -> tuple[Sweep, list]:
    """Read, check and plan a sweep; raises SweepError on any bad input, before anything runs."""
    sweep = load_sweep(path, words, methods=sorted(methods.methods()), tasks=list(targets()),
                       scales=group_options("scale"))
    return sweep, build_plan(sweep)


def _summary(table: pd.DataFrame) -> str:
    states = table.state.value_counts()
    shared = int((table.kind == "pretrain").sum())
    users = int((table.needs != "-").sum())
    return (f"{len(table)} jobs: " + ", ".join(f"{n} {s}" for s, n in states.items())
            + (f"; {shared} pre-training jobs shared by {users} target runs" if shared else ""))


def _projection(plan: list[PlannedRun], rates_from: Path, slots: Sequence[int]) -> str:
    """The projected wall time on each slot count, in one line per count."""
    if not results.run_dirs(rates_from):
        hint = (f"; {rates_from} looks like a sweep folder, try its parent {rates_from.parent}"
                if any(rates_from.glob("*/*/*/seed*")) else "")
        raise SweepError(f"--rates {rates_from}: no run directory under it (RESULTS is a results "
                         f"root that holds sweep folders, e.g. results/paper){hint}")
    rates = projection.measured_rates(rates_from)
    try:
        priced = projection.price(plan, rates)
        spans = {n: projection.makespan(plan, priced.seconds, n) for n in slots}
    except ValueError as err:
        raise SweepError(f"--rates {rates_from}: {err}") from None
    assumed = (f"; no run measured {', '.join(f'{m} {k}' for m, k in priced.assumed)}: priced at the "
               "slowest of its kind" if priced.assumed else "")
    lines = [f"projected from scratch, priced by {len(rates)} measured (method, kind) costs in "
             f"{rates_from}: {priced.core_hours:.1f} core-hours{assumed}"]
    lines += [f"  on {n} slots: {span / 3600:.1f} h" for n, span in spans.items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m slidebench.sweep", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep", help="a sweep file, e.g. sweeps/comparison.yaml")
    parser.add_argument("overrides", nargs="*", help="key=value: sweep keys or run-config overrides")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the table of runs (and which are done) without running anything")
    parser.add_argument("--rates", type=Path, default=None, metavar="RESULTS",
                        help="with --dry-run: project the sweep's wall time from scratch, each job "
                             "priced by the complete runs of its method and kind under RESULTS")
    parser.add_argument("--slots", type=int, action="append", default=None, metavar="N",
                        help="with --rates: parallel slots to project for (repeatable; default: "
                             "this machine's cores)")
    args = parser.parse_intermixed_args(argv)
    try:
        sweep, plan = prepare(args.sweep, args.overrides)
        if args.dry_run:
            table = plan_table(plan)
            with pd.option_context("display.max_rows", None, "display.width", 250,
                                   "display.max_colwidth", 120):
                print(table.to_string(index=False))
            print(f"sweep {sweep.name}: scale={sweep.scale}, launcher={sweep.launcher}; run directories: "
                  f"{sweep.root}/<method>/<task>/<variant>/seed<seed>")
            print(_summary(table))
            if args.rates is not None:
                print(_projection(plan, args.rates, args.slots or [cores()]))
            check_conflicts(plan)
            return 0
        print(f"[sweep] {sweep.name}: {len(plan)} jobs, scale={sweep.scale}, launcher={sweep.launcher}, "
              f"results in {sweep.root}", flush=True)
        tasks = execute(sweep, plan)
    except SweepError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    failed = [t for t in tasks if t.state == "failed"]
    for t in failed:
        print(f"failed: {t.run.name}: {t.error}" + (f" (log: {t.log})" if t.log else ""))
    print(f"[sweep] {len(tasks) - len(failed)}/{len(tasks)} jobs complete, {len(failed)} failed; "
          f"results: {sweep.root}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
