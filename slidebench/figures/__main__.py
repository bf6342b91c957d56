"""`python -m slidebench.figures COMMAND [options]`: one dispatcher over the figure commands.

Each command is a module with `main(argv: list[str] | None) -> int` and its own argparse options
(`COMMAND --help`); `COMMANDS` maps its name to that module, so a new figure is one module and one
line here. `all` runs `ALL` in order with the same options (fig5 takes a run directory, so it is
not in `all`); a command whose sweeps have no results at all is skipped there with its one line,
so `all` draws what the results hold. Exit status: 0 drawn, 1 runs missing or unfinished (or an
input file absent), 2 bad arguments or no results at all.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass

from slidebench.figures import PROG
from slidebench.figures.data import MissingRunsError, NoResultsError
from slidebench.sweep.spec import SweepError


@dataclass(frozen=True)
class Command:
    """A subcommand: the module whose `main(argv)` runs it, and one line of help."""

    module: str
    help: str


COMMANDS: dict[str, Command] = {
    "oracle": Command("slidebench.figures.oracle", "roll out the scripted oracle; write results/oracle.csv"),
    "fig5": Command("slidebench.figures.fig5", "fig5 RUN_DIR...: Fig. 5, generated tasks and skills "
                                                "from a run's MCAP recordings"),
    "fig6": Command("slidebench.figures.fig6", "Fig. 6, return vs iterations per target, six methods"),
    "fig7": Command("slidebench.figures.fig7", "Fig. 7, the ablations on PushEnv-A"),
    "curves": Command("slidebench.figures.curves", "curves RESULTS_DIR: any results' learning "
                                                   "curves, one panel per task, one line per "
                                                   "method and variant"),
    "pretraining": Command("slidebench.figures.pretraining", "pretraining RUN_DIR...: what a "
                                                             "SLIDE pre-training run learned "
                                                             "(generator, q, skills)"),
    "feasibility": Command("slidebench.figures.feasibility", "feasibility RUN_DIR...: how often "
                                                             "pre-training runs' skills earn "
                                                             "reward, side by side"),
    "skills": Command("slidebench.figures.skills", "skills RUN_DIR...: each pre-trained skill "
                                                   "alone on a target task, without pi_h"),
    "budget": Command("slidebench.figures.budget", "the smallest scale (scale=lab) at which the "
                                                   "paper-budget spot check's orders appeared"),
    "profile": Command("slidebench.figures.profiles", "performance profile and IQM/mean CIs"),
    "stats": Command("slidebench.figures.summary", "aggregate statistics -> paper/stats.csv"),
    "report": Command("slidebench.figures.report", "paper/REPORT.md: verdicts on the paper's claims"),
}
ALL = ("fig6", "fig7", "profile", "stats", "report")


def parser() -> argparse.ArgumentParser:
    """The command line's first word: one of the commands (each command parses the rest)."""
    p = argparse.ArgumentParser(prog=PROG, description="The paper's figures, statistics and report "
                                "from a results directory.",
                                epilog=f"`{PROG} COMMAND --help` lists a command's options.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, cmd in COMMANDS.items():
        sub.add_parser(name, help=cmd.help, add_help=False)
    sub.add_parser("all", help=f"{', '.join(ALL)} in turn, with the same options", add_help=False)
    return p


def run(name: str, argv: list[str], *, skip_empty: bool = False) -> int:
    """Run one command by name, its errors one message each; with `skip_empty`, a command whose
    sweeps have no results at all is skipped (exit 0)."""
    module = importlib.import_module(COMMANDS[name].module)
    try:
        return int(module.main(argv) or 0)
    except NoResultsError as err:
        print(f"{name}: {'skipped' if skip_empty else 'error'}: {err}", file=sys.stderr)
        return 0 if skip_empty else 2
    except (MissingRunsError, FileNotFoundError) as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return 1
    except SweepError as err:            # a malformed sweep file the figure's grid comes from
        print(f"{name}: error: {err}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Dispatch `argv[0]` to its command with the rest of the arguments, passed on verbatim."""
    argv = list(sys.argv[1:] if argv is None else argv)
    name, rest = parser().parse_args(argv[:1]).command, argv[1:]
    if name != "all":
        return run(name, rest)
    from slidebench.figures.plotting import parser as figure_options

    figure_options("all", f"{', '.join(ALL)} in turn").parse_args(rest)     # --help, bad options
    for each in ALL:
        code = run(each, rest, skip_empty=True)
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
