"""Config dataclasses from plain mappings (Hydra's output, a checkpoint's, a scenario's) and back.

Every field is checked against its type hint before the dataclass sees it, so a bad value
fails here with its full key (``env.world.pushes.enabled``), the value and what is allowed:
a word where a number belongs, a number where a switch belongs, a scalar where a section
belongs, a fraction where a count belongs.
"""

from __future__ import annotations

import dataclasses
import numbers
import types
import typing
from collections.abc import Mapping
from typing import Any


def _options(hint) -> tuple:
    """The alternatives of a union hint (``float | None`` -> (float, NoneType)), or the hint alone."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return typing.get_args(hint)
    return (hint,)


def _describe(hint) -> str:
    names = []
    for t in _options(hint):
        if t is type(None):
            names.append("null")
        elif dataclasses.is_dataclass(t):
            names.append(f"a section of {t.__name__} fields")
        elif t is bool:
            names.append("true or false")
        elif t is int:
            names.append("an integer")
        elif t is float:
            names.append("a number")
        elif t is str:
            names.append("a string")
        elif typing.get_origin(t) is tuple:
            args = typing.get_args(t)
            inner = _describe(args[0])
            names.append(
                f"a list of {inner}" if len(args) == 2 and args[1] is Ellipsis else f"a list of {len(args)} x {inner}"
            )
        elif t is dict:
            names.append("a section")
        elif typing.get_origin(t) is dict:
            names.append(f"a mapping of names to {_describe(typing.get_args(t)[1])}")
        else:
            names.append(getattr(t, "__name__", str(t)))
    return " or ".join(names)


def as_number(value, key: str) -> float:
    """A float from an int, a float or a numeric string (YAML 1.1 reads ``1e-3`` as a string); never a bool."""
    if isinstance(value, bool):
        raise ValueError(f"{key}={value!r} is invalid; expected a number, not a boolean")
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    raise ValueError(f"{key}={value!r} is invalid; expected a number")


def as_count(value, key: str, minimum: int = 1) -> int:
    """An integer >= ``minimum`` (an integral float is taken; a fraction, a bool or a word is not)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or value != int(value) or int(value) < minimum:
        raise ValueError(f"{key}={value!r} is invalid; expected an integer >= {minimum}")
    return int(value)


def _convert(value, hint, key: str):
    """``value`` checked against ``hint`` (and converted: lists to tuples, integral floats to ints)."""
    options = _options(hint)
    if value is None:
        if type(None) in options:
            return None
        raise ValueError(f"{key}=null is invalid; expected {_describe(hint)}")
    errors = []
    for t in options:
        if t is type(None):
            continue
        try:
            return _convert_one(value, t, key)
        except ValueError as exc:
            errors.append(exc)
    if len(errors) == 1:
        raise errors[0]
    raise ValueError(f"{key}={value!r} is invalid; expected {_describe(hint)}")


def _convert_one(value, t, key: str):
    if dataclasses.is_dataclass(t):
        if not isinstance(value, Mapping):
            raise ValueError(
                f"{key}={value!r} is invalid; expected a section of {t.__name__} fields (key: value lines)"
            )
        return build(t, value, key)
    if t is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{key}={value!r} is invalid; expected true or false")
        return value
    if t is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or value != int(value):
            raise ValueError(f"{key}={value!r} is invalid; expected an integer")
        return int(value)
    if t is float:
        return as_number(value, key)
    if t is str:
        if not isinstance(value, str):
            raise ValueError(f"{key}={value!r} is invalid; expected a string")
        return value
    if typing.get_origin(t) is tuple:
        if isinstance(value, (str, Mapping)) or not isinstance(value, (list, tuple)):
            raise ValueError(f"{key}={value!r} is invalid; expected {_describe(t)}")
        args = typing.get_args(t)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ValueError(f"{key}={list(value)!r} is invalid; expected {_describe(t)}")
        return tuple(_convert(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if typing.get_origin(t) is dict:
        if not isinstance(value, Mapping):
            raise ValueError(f"{key}={value!r} is invalid; expected {_describe(t)}")
        kt, vt = typing.get_args(t)
        return {_convert(k, kt, f"{key} (a name)"): _convert(v, vt, f"{key}.{k}") for k, v in value.items()}
    if t is dict:
        if not isinstance(value, Mapping):
            raise ValueError(f"{key}={value!r} is invalid; expected a section (key: value lines)")
        return to_dict(value)
    if t is Any or t is object:
        return value
    raise TypeError(f"{key}: no reader for type {t!r}")  # a config class declared a type this module cannot read


def build(cls: type, data: Mapping[str, Any], path: str) -> Any:
    """Instantiate dataclass ``cls`` from a mapping whose keys are its fields, checking every value's type."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}={data!r} is invalid; expected a section of {cls.__name__} fields (key: value lines)")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {[f'{path}.{k}' for k in unknown]}; allowed: {sorted(names)}")
    kwargs = {key: _convert(value, hints[key], f"{path}.{key}") for key, value in data.items()}
    try:
        return cls(**kwargs)
    except ValueError as exc:
        raise ValueError(_with_path(str(exc), path, names)) from exc


def _with_path(message: str, path: str, names: list[str]) -> str:
    """A dataclass's own validation message with its full key: ``camera.hfov_deg must ...`` raised
    in section ``env.coverage.camera`` reads ``env.coverage.camera.hfov_deg must ...``."""
    if message.startswith(path):
        return message
    section = path.rsplit(".", 1)[-1]
    if message.startswith(section + "."):
        message = message[len(section) + 1 :]
    first = message.split("=", 1)[0].split(" ", 1)[0].split("[", 1)[0].split(".", 1)[0]
    return f"{path}.{message}" if first in names else f"{path}: {message}"


def to_dict(config) -> dict:
    """A dataclass as plain data (dicts, lists, numbers, strings) that :func:`build` turns back into it."""

    def plain(v):
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, Mapping):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    return plain(config)


def env_config_from_dict(data: Mapping[str, Any]):
    """An :class:`~avist_ma.envs.config.EnvConfig` from the ``env`` block of a config or a checkpoint."""
    from avist_ma.envs.config import EnvConfig, drop_retired

    return build(EnvConfig, drop_retired(data), "env")


def env_config_to_dict(config) -> dict:
    """The inverse of :func:`env_config_from_dict`."""
    return to_dict(config)
