"""Frozen dataclasses from plain JSON data, field by field, with one-line errors.

The inverse of ``dataclasses.asdict`` followed by ``json.loads``: nested dataclasses, tuples
(fixed-length or ``tuple[X, ...]``), ``dict[str, X]``, optional fields (``X | None``) and
numbers written as integers for float fields are rebuilt from their type hints, so that a
configuration read back from JSON equals the one written. Used for the sensor configuration
(``sim.bno055.config_from_dict``) and the experiment spec (``scenarios.spec.TrialSpec``).

Nothing of the project is imported here (the contract layer, ``tests/test_import_graph.py``).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any


def from_plain(cls: type, data: Any, where: str, *, error: type[Exception] = ValueError) -> Any:
    """``cls`` (a dataclass) from its plain (JSON) form ``data``.

    ``where`` names the value in error messages (``"sensor"`` -> ``sensor.clock.imu_rate_hz``);
    a missing mapping, an unknown field, a wrongly shaped value or a value ``cls`` refuses
    (``ValueError`` or ``TypeError`` from its constructor or validation) raises ``error`` with a
    one-line message naming the field.
    """
    if not isinstance(data, Mapping):
        raise error(f"{where}: expected an object, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise error(f"{where}: unknown field(s) {unknown}; allowed: {sorted(names)}")
    kwargs = {k: _convert(hints[k], v, f"{where}.{k}", error) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise error(f"{where}: {exc}") from None


def _convert(hint: Any, value: Any, where: str, error: type[Exception]) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        if str in options and isinstance(value, str):
            return value
        for option in options:
            if option is not str:
                return _convert(option, value, where, error)
        return value
    if dataclasses.is_dataclass(hint):
        return from_plain(hint, value, where, error=error)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise error(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]", error)
                         for i, v in enumerate(value))
        if len(args) != len(value):
            raise error(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, f"{where}[{i}]", error)
                     for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin is dict:
        if not isinstance(value, Mapping):
            raise error(f"{where}: expected an object, got {value!r}")
        return {k: _convert(args[1], v, f"{where}.{k}", error) for k, v in value.items()}
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value
