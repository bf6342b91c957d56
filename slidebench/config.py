"""Typed config sections: a hydra/OmegaConf mapping -> a learner's config dataclass, checked.

Every learner config is a dataclass whose fields document their defaults and sources. A mapping
from the yaml is turned into one here; an unknown key or a value of the wrong type raises one
ValueError that names the full key and the allowed keys or type, before any compute starts.
`UniqueKeyLoader` reads the project's own YAML files (sweeps, task spaces) the same strict way.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypeVar

import yaml

T = TypeVar("T")
FOLDER_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.]*$")
"""A name that becomes one folder of the results layout (a scale, a variant): no "..", no "."
or hidden folder, no separator."""


class UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, except that a key given twice in one mapping is an error (plain YAML
    keeps the last one silently, so a second `seeds:` would replace the first unseen)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _check(where: str, value: Any, annotation: Any) -> Any:
    origin = typing.get_origin(annotation)
    if annotation is Any:
        return value
    if isinstance(annotation, type) and dataclasses.is_dataclass(annotation):
        return build(annotation, value, where)     # a nested section: its own keys checked
    if origin is Literal:
        choices = typing.get_args(annotation)
        if value not in choices:
            raise ValueError(f"{where}: got {value!r}, expected one of {', '.join(map(repr, choices))}")
        return value
    if origin in (typing.Union, types.UnionType):
        errors = []
        for option in typing.get_args(annotation):
            if option is type(None):
                if value is None:
                    return None
                continue
            try:
                return _check(where, value, option)
            except ValueError as err:
                errors.append(str(err))
        raise ValueError(errors[0] if errors else f"{where}: got {value!r}")
    if origin is tuple:
        args = typing.get_args(annotation)
        if not isinstance(value, list | tuple) or len(value) != len(args):
            raise ValueError(f"{where}: got {value!r}, expected a list of {len(args)} values")
        return tuple(_check(f"{where}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ValueError(f"{where}: expected a mapping, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: got {value!r}, expected a number")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: got {value!r}, expected an integer")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where}: got {value!r}, expected true or false")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ValueError(f"{where}: got {value!r}, expected a string")
        return value
    return value


def positive_int(text: str) -> int:
    """argparse type for the command lines: an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a positive integer")
    return value


def check_keys(where: str, raw: Any, allowed: Sequence[str], required: Sequence[str] = ()) -> None:
    """ValueError naming `where` unless `raw` is a mapping with only `allowed` keys and every
    `required` one (for the project's YAML files; dataclass sections go through `build`)."""
    if not isinstance(raw, Mapping):
        raise ValueError(f"{where}: expected a mapping with keys {', '.join(allowed)}, got {raw!r}")
    unknown = sorted(set(raw) - set(allowed), key=str)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: "
                         f"{', '.join(allowed)}")
    missing = [k for k in required if k not in raw]
    if missing:
        raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")


def build(cls: type[T], mapping: Mapping[str, Any] | None, where: str) -> T:
    """`cls(**mapping)` with every key and value checked against the dataclass's fields; a field
    whose type is itself a dataclass is a section, built from its own mapping the same way."""
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    if mapping is not None and not isinstance(mapping, Mapping):
        raise ValueError(f"{where}: got {mapping!r}, expected a mapping with keys "
                         f"{', '.join(fields)}")
    mapping = dict(mapping or {})
    section = where or "the config"
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ValueError(f"{section}: unknown key(s) {', '.join(map(repr, unknown))}; "
                         f"allowed: {', '.join(fields)}")
    missing = [name for name, f in fields.items() if name not in mapping
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ValueError(f"{section}: missing key(s) {', '.join(missing)}")
    hints = typing.get_type_hints(cls)
    values = {k: _check(f"{where}.{k}" if where else k, v, hints[k]) for k, v in mapping.items()}
    return cls(**values)
