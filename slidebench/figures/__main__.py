"""`python -m slidebench.figures COMMAND [options]`: one dispatcher over the figure commands.

Each command is a module with `main(argv: list[str] | None) -> int`; `COMMANDS` maps its name to
that module, so a new figure is one module and one line here. `fig5` belongs to the recording
issue (slidebench/figures/fig5.py, `fig5 RUN_DIR`); until that module exists the command says so.
`all` runs `ALL` in order with the same options (fig5 takes a run directory, so it is not in `all`).
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass

from slidebench.figures.data import MissingRunsError


@dataclass(frozen=True)
class Command:
    """A subcommand: the module whose `main(argv)` runs it, and one line of help."""

    module: str
    help: str


COMMANDS: dict[str, Command] = {
    "oracle": Command("slidebench.figures.oracle", "roll out the scripted oracle; write results/oracle.csv"),
    "fig5": Command("slidebench.figures.fig5", "Fig. 5, generated tasks and skills from MCAP recordings "
                                                "(issue 6): fig5 RUN_DIR"),
    "fig6": Command("slidebench.figures.fig6", "Fig. 6, return vs iterations per target, six methods"),
    "fig7": Command("slidebench.figures.fig7", "Fig. 7, the ablations on PushEnv-A"),
    "curves": Command("slidebench.figures.curves", "curves RESULTS_DIR: any results' learning "
                                                   "curves, one panel per task, one line per "
                                                   "method and variant"),
    "profile": Command("slidebench.figures.profiles", "performance profile and IQM/mean CIs"),
    "stats": Command("slidebench.figures.summary", "aggregate statistics -> paper/stats.csv"),
    "report": Command("slidebench.figures.report", "paper/REPORT.md: verdicts on the paper's claims"),
}
ALL = ("fig6", "fig7", "profile", "stats", "report")


def usage() -> str:
    """The list of commands."""
    width = max(map(len, [*COMMANDS, "all"]))
    lines = ["usage: python -m slidebench.figures COMMAND [--results results/] [--out paper/] "
             "[--allow-missing]", "", "commands:"]
    lines += [f"  {name:<{width}}  {cmd.help}" for name, cmd in COMMANDS.items()]
    lines.append(f"  {'all':<{width}}  {', '.join(ALL)}")
    return "\n".join(lines)


def run(name: str, argv: list[str]) -> int:
    """Run one command by name; a command whose module is not there yet says so (exit 2)."""
    command = COMMANDS[name]
    try:
        module = importlib.import_module(command.module)
    except ModuleNotFoundError as err:
        if err.name != command.module:
            raise
        print(f"{name}: not available yet ({command.module.replace('.', '/')}.py does not exist)",
              file=sys.stderr)
        return 2
    try:
        return int(module.main(argv) or 0)
    except (MissingRunsError, FileNotFoundError) as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    """Dispatch `argv[0]` to its command with the rest of the arguments."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name == "all":
        for each in ALL:
            code = run(each, rest)
            if code:
                return code
        return 0
    if name not in COMMANDS:
        print(f"unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    return run(name, rest)


if __name__ == "__main__":
    sys.exit(main())
