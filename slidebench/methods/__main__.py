"""`python -m slidebench.methods new NAME`: write a new method adapter that already runs.

It writes two files and nothing else: slidebench/methods/NAME.py (an adapter acting uniformly at
random, with a config dataclass of one key and its contract declared) and
slidebench/conf/method/NAME.yaml (its config). As written, the method registers, runs
(`python -m slidebench.run method=NAME`) and passes the registry-wide contract tests
(tests/test_methods.py); replacing its body with the method is what is left.

Exit status: 0 written, 2 a name it refuses (nothing written).
"""

from __future__ import annotations

import argparse
import ast
import keyword
import re
import string
import sys
from collections.abc import Sequence
from pathlib import Path

import slidebench.methods as package
from slidebench.methods import methods

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
"""The `slidebench` package folder the files go into (its methods/ and conf/method/)."""

MODULE = string.Template('''\
"""${name}: uniform random actions within the env's bounds (the scaffold's stand-in method).

Written by `python -m slidebench.methods new ${name}`. To make it a method, replace the bodies of
`act`, `observe` and `end_episode` (and `begin_episode` / `skills_state_dict` / `load_skills` if it
pre-trains), keep every RNG and learner in `state_dict` so that runs repeat and resume exactly,
give each setting a field in `${cls}Config` (and a line in conf/method/${name}.yaml), and keep
`contract` true to what the method does. The calls and their order: slidebench/methods/protocol.py.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from slidebench.core import EnvInfo, Episode, ParamsChoice, Phase, Transition
from slidebench.methods import register
from slidebench.methods.schema import Contract, MethodConfig, configure


@dataclass(frozen=True)
class ${cls}Config(MethodConfig):
    """${name}'s settings: the keys of conf/method/${name}.yaml besides `name`. The shared `stage`
    section comes from MethodConfig; a learner section is a field typed by its config dataclass
    (e.g. `sac: SACConfig = field(default_factory=SACConfig)`, from slidebench/learners/sac.py)."""

    spread: float = 1.0
    """Fraction of each action dimension's range the random actions cover, centred on its middle
    (1: all of it)."""

    def __post_init__(self) -> None:
        if not 0 < self.spread <= 1:
            raise ValueError(f"method.spread: got {self.spread}, expected a number in (0, 1]")


@register("${name}")
class ${cls}:
    """${name} as a method adapter (see the module docstring)."""

    pretrains = False
    config = ${cls}Config
    contract = Contract(metrics=(), spans_actions=True)

    def __init__(self, info: EnvInfo, cfg: Mapping[str, Any], seed: int, device: str = "cpu"
                 ) -> None:
        self.cfg = configure(self.config, cfg, device)
        middle = (info.action_low + info.action_high) / 2
        half = (info.action_high - info.action_low) / 2 * self.cfg.spread
        self.low, self.high = middle - half, middle + half
        self.rng = np.random.default_rng(seed)

    def begin_episode(self, phase: Phase, rng: np.random.Generator) -> ParamsChoice:
        return None

    def act(self, obs: np.ndarray, phase: Phase, explore: bool) -> np.ndarray:
        return self.rng.uniform(self.low, self.high)

    def current_skill(self) -> int | None:
        return None

    def observe(self, transition: Transition, phase: Phase) -> dict[str, float]:
        return {}

    def end_episode(self, episode: Episode, phase: Phase) -> dict[str, float]:
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]

    def skills_state_dict(self) -> dict[str, Any]:
        return {}

    def load_skills(self, state: Mapping[str, Any]) -> None:
        if state:
            raise ValueError("pretrained: method '${name}' does not pre-train; it has no skills "
                             "to load")
''')

CONFIG = string.Template('''\
# ${name} (slidebench/methods/${name}.py): uniform random actions, written by
# `python -m slidebench.methods new ${name}`. Every key besides `name` is a field of ${cls}Config,
# documented there; a key it does not have is an error before any compute.
defaults:
  - /learner/stage@stage   # replay and update schedule (methods/schema.py); scale profiles set it
  - _self_

name: ${name}
spread: 1.0              # fraction of each action dimension's range the random actions cover
''')


def class_name(name: str) -> str:
    """The adapter's class name for a method name: my_method -> MyMethod."""
    return "".join(part.capitalize() for part in name.split("_"))


def files_for(name: str, root: Path) -> tuple[Path, Path]:
    """Where the method's module and config go under the package folder `root`."""
    return root / "methods" / f"{name}.py", root / "conf" / "method" / f"{name}.yaml"


def check_name(name: str, root: Path) -> None:
    """ValueError unless `name` can be a new method: a lowercase identifier that no module,
    config, registered method or name of the slidebench.methods package already uses."""
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name) or keyword.iskeyword(name):
        raise ValueError(f"method name {name!r}: expected a lowercase Python identifier that is "
                         "not a keyword (letters, digits and _, starting with a letter), "
                         "e.g. my_method")
    for path in (*files_for(name, root), root / "methods" / name):
        if path.exists():
            raise ValueError(f"method name {name!r}: {path} already exists")
    if name in methods():
        raise ValueError(f"method name {name!r}: a method of that name is already registered")
    if hasattr(package, name):
        raise ValueError(f"method name {name!r}: slidebench.methods.{name} already names "
                         "something else (a module of that name would replace it)")
    taken = {class_name(name), f"{class_name(name)}Config"} & _imported_names()
    if taken:
        raise ValueError(f"method name {name!r}: the generated class {min(taken)} would hide "
                         f"the {min(taken)} its module imports")


def _imported_names() -> set[str]:
    """The names the generated module imports (its classes must not hide them)."""
    tree = ast.parse(MODULE.substitute(name="x", cls="X"))
    return {alias.asname or alias.name for node in ast.walk(tree)
            if isinstance(node, ast.Import | ast.ImportFrom) for alias in node.names}


def scaffold(name: str, root: Path = PACKAGE_ROOT) -> list[Path]:
    """Write the new method's module and config under the package folder `root`; returns them."""
    check_name(name, root)
    module, config = files_for(name, root)
    fields = {"name": name, "cls": class_name(name)}
    module.write_text(MODULE.substitute(fields))
    config.write_text(CONFIG.substitute(fields))
    return [module, config]


def _shown(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m slidebench.methods", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    new = commands.add_parser("new", help="write a new method adapter and its config")
    new.add_argument("name", help="the method's name, a lowercase identifier, e.g. my_method")
    args = parser.parse_args(argv)
    try:
        written = scaffold(args.name)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {_shown(path)}")
    print("next:\n"
          f"  python -m slidebench.run method={args.name} task=PushEnv-A scale=smoke"
          f"   # one run, seconds\n"
          f"  python -m pytest tests/test_methods.py -k {args.name} -m ''"
          f"   # the contract tests")
    return 0


if __name__ == "__main__":
    sys.exit(main())
