"""`python -m slidebench.bench {env,learner,record,iteration} [options] [--json PATH]`: benchmarks.

Each benchmark is a module of this package with `run(args) -> dict` (it prints its own table and
returns its numbers) and optionally `add_arguments(parser)` for its options. Only the chosen
module is imported, so the env benchmark runs without importing torch or the learner code.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from types import ModuleType

BENCHMARKS = {"env": "environment step, reset and render against raw MuJoCo",
              "learner": "learner update throughput against reference implementations",
              "record": "MCAP recording cost per recorded step and per training iteration",
              "iteration": "a full SLIDE pre-training iteration (env step and every update)"}


def _load(command: str) -> ModuleType:
    """The benchmark module `slidebench.bench.<command>`, or SystemExit saying it is missing."""
    module_name = f"slidebench.bench.{command}"
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        if error.name != module_name:
            raise
        raise SystemExit(f"{module_name} is missing: the {command} benchmark is not written yet "
                         f"(expected {module_name}.run(args))") from None


def main(argv: list[str] | None = None) -> dict:
    """Parse the command line, run one benchmark, write `--json` if given; returns its dict."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog="python -m slidebench.bench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="{" + ",".join(BENCHMARKS) + "}")
    subparsers = {name: sub.add_parser(name, help=help_) for name, help_ in BENCHMARKS.items()}
    command = next((a for a in argv if not a.startswith("-")), "")
    module = _load(command) if command in BENCHMARKS else None
    if module is not None:
        if hasattr(module, "add_arguments"):
            module.add_arguments(subparsers[command])
        if not any(a.dest == "json" for a in subparsers[command]._actions):
            subparsers[command].add_argument("--json", type=Path, default=None, metavar="PATH",
                                             help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    assert module is not None
    results = module.run(args)
    path = getattr(args, "json", None)
    if path is not None and isinstance(results, dict):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2, default=str) + "\n")
        print(f"wrote {path}")
    return results if isinstance(results, dict) else {}


if __name__ == "__main__":
    main()
