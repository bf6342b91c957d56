"""Task-parameter spaces and target tasks, loaded from the data files in top-level ``tasks/``.

A task family's parameter space W (paper, "Background") is data, not code: each family has one YAML
file naming its parameters (categorical with choices, or continuous with a range) and its target
tasks. This module turns those files into frozen objects that sample and validate parameter dicts.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from slidebench.config import UniqueKeyLoader, check_keys

Params = dict[str, Any]

_PACKAGE_DIR = Path(__file__).resolve().parents[1]
_SPEC_FILES = {"PushEnv": "push_env.yaml", "TidyEnv": "tidy_env.yaml"}


def tasks_dir() -> Path:
    """The folder holding the task-space files (top-level ``tasks/`` of the checkout)."""
    return _PACKAGE_DIR.parent / "tasks"


@dataclass(frozen=True)
class Parameter:
    """One task parameter: a categorical choice or a continuous value in [low, high]."""

    name: str
    kind: Literal["categorical", "continuous"]
    meaning: str
    unit: str = "-"
    choices: tuple[str, ...] = ()
    low: float = math.nan
    high: float = math.nan

    def sample(self, rng: np.random.Generator) -> Any:
        """A uniform draw from this parameter's domain."""
        if self.kind == "categorical":
            return self.choices[int(rng.integers(len(self.choices)))]
        return float(rng.uniform(self.low, self.high))

    def allowed(self) -> str:
        """The domain, spelled for error messages."""
        if self.kind == "categorical":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        return f"a number in [{self.low}, {self.high}] {self.unit}"

    def validate(self, value: Any) -> Any:
        """The value in canonical form, or ValueError naming the field and the allowed domain."""
        if self.kind == "categorical":
            if isinstance(value, str) and value in self.choices:
                return value
            raise ValueError(f"task parameter {self.name!r}: got {value!r}, expected {self.allowed()}")
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise ValueError(f"task parameter {self.name!r}: got {value!r}, expected {self.allowed()}")
        number = float(value)
        if not (math.isfinite(number) and self.low <= number <= self.high):
            raise ValueError(f"task parameter {self.name!r}: got {value!r}, expected {self.allowed()}")
        return number


@dataclass(frozen=True)
class TaskSpace:
    """A family's parameter space W: independent parameters, uniform sampling, validation."""

    family: str
    parameters: tuple[Parameter, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for parameter in self.parameters:
            if parameter.name == name:
                return parameter
        raise KeyError(f"{self.family} has no task parameter {name!r}; valid: {', '.join(self.names)}")

    def sample(self, rng: np.random.Generator) -> Params:
        """w ~ Uniform(W): every parameter drawn independently."""
        return {p.name: p.sample(rng) for p in self.parameters}

    def validate(self, params: Mapping[str, Any]) -> Params:
        """The normalised dict; ValueError for a missing, unknown or out-of-domain field."""
        if not isinstance(params, Mapping):
            raise ValueError(f"{self.family} task parameters must be a dict, got {type(params).__name__}")
        unknown = sorted(set(params) - set(self.names), key=repr)
        if unknown:
            raise ValueError(
                f"{self.family}: unknown task parameter(s) {', '.join(map(repr, unknown))}; "
                f"valid: {', '.join(self.names)}"
            )
        missing = [p for p in self.parameters if p.name not in params]
        if missing:
            raise ValueError(f"{self.family}: missing task parameter(s) "
                             + "; ".join(f"{p.name!r} ({p.allowed()})" for p in missing))
        return {p.name: p.validate(params[p.name]) for p in self.parameters}


@dataclass(frozen=True)
class Target:
    """A named target task: one fixed parameter vector of its family."""

    name: str
    family: str
    meaning: str
    params: Params


_PARAMETER_KEYS = {"categorical": ("name", "kind", "meaning", "unit", "choices"),
                   "continuous": ("name", "kind", "meaning", "unit", "low", "high")}
_FILE_KEYS = ("family", "parameters", "targets")
_TARGET_KEYS = ("meaning", "params")


def _parse_parameter(where: str, raw: Any) -> Parameter:
    kind = raw.get("kind") if isinstance(raw, Mapping) else None
    if kind not in _PARAMETER_KEYS:
        raise ValueError(f"{where}: kind {kind!r}; allowed: 'categorical', 'continuous'")
    allowed = _PARAMETER_KEYS[kind]
    check_keys(where, raw, allowed, tuple(k for k in allowed if k != "unit"))
    name, meaning, unit = str(raw["name"]), str(raw["meaning"]), str(raw.get("unit", "-"))
    if kind == "categorical":
        choices = raw["choices"]
        if not isinstance(choices, list) or not choices or len(set(map(str, choices))) != len(choices):
            raise ValueError(f"{where}: choices: expected a non-empty list of distinct names, "
                             f"got {choices!r}")
        return Parameter(name, "categorical", meaning, unit, choices=tuple(str(c) for c in choices))
    bounds = {}
    for key in ("low", "high"):
        value = raw[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: {key}: got {value!r}, expected a number")
        bounds[key] = float(value)
    if not bounds["low"] < bounds["high"]:
        raise ValueError(f"{where}: needs low < high, got [{bounds['low']}, {bounds['high']}]")
    return Parameter(name, "continuous", meaning, unit, low=bounds["low"], high=bounds["high"])


@functools.cache
def _load(family: str) -> tuple[TaskSpace, tuple[Target, ...]]:
    """The family's space and targets from its file; one ValueError naming the file and the
    parameter or target for anything malformed (a typo'd key, a repeated name, an out-of-range
    target value), so a hand-edited spec fails before any compute."""
    path = tasks_dir() / _SPEC_FILES[family]
    where = f"tasks/{path.name}"
    try:
        raw = yaml.load(path.read_text(), Loader=UniqueKeyLoader)
    except yaml.YAMLError as err:
        raise ValueError(f"{where}: not valid YAML ({err})") from None
    check_keys(where, raw, _FILE_KEYS, ("parameters",))
    if not isinstance(raw["parameters"], list) or not raw["parameters"]:
        raise ValueError(f"{where}: parameters: expected a non-empty list")
    parameters = tuple(
        _parse_parameter(f"{where}: parameter {i} {p.get('name') if isinstance(p, Mapping) else p!r}", p)
        for i, p in enumerate(raw["parameters"]))
    names = [p.name for p in parameters]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"{where}: parameter name(s) {', '.join(map(repr, repeated))} given twice")
    space = TaskSpace(family, parameters)
    bodies = raw.get("targets") or {}
    if not isinstance(bodies, Mapping):
        raise ValueError(f"{where}: targets: expected a mapping of target name to its params")
    targets = []
    for name, body in bodies.items():
        check_keys(f"{where}: target {name!r}", body, _TARGET_KEYS, ("params",))
        try:
            params = space.validate(body["params"])
        except (ValueError, TypeError) as err:
            raise ValueError(f"{where}: target {name!r}: {err}") from None
        targets.append(Target(name, family, str(body.get("meaning", "")), params))
    return space, tuple(targets)


def families() -> tuple[str, ...]:
    """Names of the task families."""
    return tuple(_SPEC_FILES)


def env_names() -> list[str]:
    """Every valid `make_env` name: the families, then the targets."""
    return [*families(), *targets()]


def task_space(family: str) -> TaskSpace:
    """The parameter space of a family ("PushEnv" or "TidyEnv")."""
    if family not in _SPEC_FILES:
        raise ValueError(f"unknown task family {family!r}; valid: {', '.join(_SPEC_FILES)}")
    return _load(family)[0]


def targets(family: str | None = None) -> dict[str, Target]:
    """Target tasks by name, for one family or all of them."""
    chosen = [family] if family is not None else list(_SPEC_FILES)
    for name in chosen:
        task_space(name)
    return {t.name: t for name in chosen for t in _load(name)[1]}
