"""Every command-line entry point's `--help`: the usage line names `python -m slidebench.<name>`
(not `__main__.py`), and the help lists its subcommands and options.

Run in process through each entry point's `main(argv)`, imported at collection as the other
tests do (a first import of the methods inside a captured test leaves a handle on the captured
stderr); `slidebench.run` is hydra's (its `--help` is hydra's own) and is not checked here.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

from slidebench.bench import __main__ as bench
from slidebench.figures import __main__ as figures

# `python -m <name>` -> (the module holding its main, words its help must show)
CLIS: dict[str, tuple[str, tuple[str, ...]]] = {
    "slidebench.figures": ("slidebench.figures.__main__", (*figures.COMMANDS, "all")),
    "slidebench.bench": ("slidebench.bench.__main__", tuple(bench.BENCHMARKS)),
    "slidebench.sweep": ("slidebench.sweep.__main__", ("--dry-run", "--rates", "--slots")),
    "slidebench.methods": ("slidebench.methods.__main__", ("new",)),
    "slidebench.replay": ("slidebench.record.replay", ("--episode", "--out", "--list")),
    "slidebench.demo": ("slidebench.demo", ("--episodes", "--seed")),
}
# entry points that are another's implementation, or not argparse
SAME_AS = {"slidebench.record.replay": "slidebench.replay", "slidebench.bench.learner": "slidebench.bench",
           "slidebench.run": None}


def _module(name: str) -> ModuleType | None:
    """The module, or None where this checkout lacks it (a command still being written)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as err:
        if err.name != name:
            raise
        return None


MODULES = {name: _module(module) for name, (module, _) in CLIS.items()}


def help_text(main: Callable[[list[str]], object], argv: list[str],
              capsys: pytest.CaptureFixture[str]) -> str:
    """What `main(argv + ['--help'])` prints; it must exit 0."""
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--help"])
    assert exit_info.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("name", list(CLIS))
def test_help_names_the_command_and_its_subcommands(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    module, words = MODULES[name], CLIS[name][1]
    if module is None:
        pytest.skip(f"{CLIS[name][0]} is not in this checkout")
    text = help_text(module.main, [], capsys)
    assert text.startswith(f"usage: python -m {name} "), text.splitlines()[0]
    for word in words:
        assert re.search(rf"(^|\s|\{{|,){re.escape(word)}(\s|,|\}}|$)", text, re.M), (name, word)


@pytest.mark.parametrize("command", [*figures.COMMANDS, "all"])
def test_each_figure_command_has_its_own_usage(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    text = help_text(figures.main, [command], capsys)
    assert text.startswith(f"usage: python -m slidebench.figures {command} "), text.splitlines()[0]
    assert re.search(r"^  --(?!help)", text, re.M), text               # its options are listed


@pytest.mark.parametrize("command", list(bench.BENCHMARKS))
def test_each_benchmark_has_its_own_usage(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    text = help_text(bench.main, [command], capsys)
    assert text.startswith(f"usage: python -m slidebench.bench {command} "), text.splitlines()[0]
    assert "--json" in text


def test_every_entry_point_is_checked() -> None:
    """A new `python -m` module must join CLIS (or SAME_AS), so its help is checked too."""
    package = Path(figures.__file__).resolve().parents[1]
    found = set()
    for path in package.rglob("*.py"):
        if 'if __name__ == "__main__":' in path.read_text():
            parts = path.relative_to(package.parent).with_suffix("").parts
            found.add(".".join(parts[:-1] if parts[-1] == "__main__" else parts))
    assert found <= set(CLIS) | set(SAME_AS), found - set(CLIS) - set(SAME_AS)
