"""`python -m slidebench.sweep SWEEP.yaml [--dry-run] [key=value ...]` (see slidebench/sweep/__init__.py).

Exit status: 0 every run complete, 1 some run failed (the others were finished), 2 bad input
(nothing was run).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import pandas as pd

from slidebench import methods
from slidebench.envs.spec import targets
from slidebench.sweep.launch import execute
from slidebench.sweep.plan import build_plan, check_conflicts, group_options, plan_table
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m slidebench.sweep", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep", help="a sweep file, e.g. sweeps/comparison.yaml")
    parser.add_argument("overrides", nargs="*", help="key=value: sweep keys or run-config overrides")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the table of runs (and which are done) without running anything")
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
