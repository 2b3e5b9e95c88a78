"""YAML configuration loading with errors that name the offending key.

pydrake's typed loader (``yaml_load_typed``) does the conversion; before it
runs, the untyped document is checked against the dataclass schema so that an
unknown key, a wrong type or a wrong list length is reported with its full
path (``params.m[1]``), which the typed loader alone does not always do.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path

from pydrake.common.yaml import yaml_load, yaml_load_typed


class ConfigError(ValueError):
    """A configuration file or value is invalid; the message names the key."""


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check(schema, data, path: str) -> None:
    """Recursively check ``data`` against ``schema``; raise ConfigError."""
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if dataclasses.is_dataclass(schema):
        if any(isinstance(f.type, str) for f in dataclasses.fields(schema)):
            # pydrake's typed loader reads field.type directly and cannot resolve strings.
            raise TypeError(
                f"schema {schema.__name__} has string annotations (from __future__ import "
                "annotations?); pydrake's typed YAML loader needs real types"
            )
        if not isinstance(data, dict):
            raise ConfigError(f"{path or 'document'} must be a mapping, got {data!r}")
        hints = typing.get_type_hints(schema)
        names = {f.name for f in dataclasses.fields(schema)}
        unknown = sorted(set(data) - names)
        moved = getattr(schema, "MOVED_KEYS", {})  # keys a schema change moved, with their new place
        for key in unknown:
            if key in moved:
                raise ConfigError(f"{'.'.join(filter(None, [path, key]))}: this key moved to "
                                  f"{'.'.join(filter(None, [path, moved[key]]))}")
        if unknown:
            where = f" in {path}" if path else ""
            raise ConfigError(
                f"unknown key {'.'.join(filter(None, [path, unknown[0]]))!r}{where}; "
                f"allowed keys: {', '.join(sorted(names))}"
            )
        for key, value in data.items():
            _check(hints[key], value, f"{path}.{key}" if path else key)
    elif hasattr(schema, "__fields__") and isinstance(schema.__fields__, tuple):
        # pydrake's own serializable structs (e.g. SimulatorConfig) list their fields here.
        if not isinstance(data, dict):
            raise ConfigError(f"{path} must be a mapping, got {data!r}")
        fields = {f.name: f.type for f in schema.__fields__}
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ConfigError(
                f"unknown key {path + '.' + unknown[0]!r}; allowed keys: {', '.join(sorted(fields))}"
            )
        for key, value in data.items():
            _check(fields[key], value, f"{path}.{key}")
    elif origin is typing.Union:
        if type(None) in args and data is None:
            return
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                _check(a, data, path)
                return
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if errors else f"{path}: bad value {data!r}")
    elif origin in (list, typing.List):
        if not isinstance(data, list):
            raise ConfigError(f"{path} must be a list, got {data!r}")
        for i, item in enumerate(data):
            _check(args[0], item, f"{path}[{i}]")
    elif origin in (dict, typing.Dict):
        if not isinstance(data, dict):
            raise ConfigError(f"{path} must be a mapping, got {data!r}")
        for k, v in data.items():
            _check(args[1], v, f"{path}.{k}")
    elif schema is float:
        if isinstance(data, str):
            # YAML 1.1 reads 1e-6 (no dot) as a string; the typed loader converts it.
            text = data.strip().lower()
            if text in (".inf", "inf", "-.inf", "-inf", "+.inf"):
                return
            try:
                value = float(text)
            except ValueError:
                raise ConfigError(f"{path} must be a number, got {data!r}") from None
        elif _is_number(data):
            value = float(data)
        else:
            raise ConfigError(f"{path} must be a number, got {data!r}")
        if math.isnan(value):  # +-inf is legal (open time windows); domain checks reject it elsewhere
            raise ConfigError(f"{path} must be a number, got {data!r}")
    elif schema is int:
        if not isinstance(data, int) or isinstance(data, bool):
            raise ConfigError(f"{path} must be an integer, got {data!r}")
    elif schema is bool:
        if not isinstance(data, bool):
            raise ConfigError(f"{path} must be true or false, got {data!r}")
    elif schema is str:
        if not isinstance(data, str):
            raise ConfigError(f"{path} must be a string, got {data!r}")


def load_config(schema, *, filename=None, data=None, child_name=None):
    """Load a dataclass ``schema`` from a YAML file or string.

    Args:
        schema: a dataclass type whose fields pydrake's typed loader supports.
        filename: path to a YAML file (exclusive with ``data``).
        data: YAML text.
        child_name: optional top-level key whose value is the document.

    Returns:
        An instance of ``schema``; fields absent from the document keep their
        defaults.

    Raises:
        ConfigError: unknown key, wrong type, or unreadable file; the message
            names the key path.
    """
    if (filename is None) == (data is None):
        raise ValueError("give exactly one of filename= or data=")
    if filename is not None:
        p = Path(filename)
        if not p.is_file():
            raise ConfigError(f"configuration file {p} does not exist")
        text = p.read_text()
    else:
        text = data
    try:
        raw = yaml_load(data=text)
    except Exception as e:  # noqa: BLE001 - the YAML parser's own message is what helps
        raise ConfigError(f"cannot parse YAML: {e}") from e
    if raw is None:
        raw = {}
    if child_name is not None:
        if not isinstance(raw, dict) or child_name not in raw:
            raise ConfigError(f"missing top-level key {child_name!r}")
        raw = raw[child_name]
    _check(schema, raw, "")
    try:
        if child_name is None:
            return yaml_load_typed(schema=schema, data=text)
        return yaml_load_typed(schema=schema, data=text, child_name=child_name)
    except Exception as e:  # noqa: BLE001 - re-raised with context
        raise ConfigError(f"invalid configuration: {e}") from e
