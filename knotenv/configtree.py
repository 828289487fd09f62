"""The one config engine behind every config tree (knot env, loom cycle, training).

A config tree is a dataclass of *sections*, each a dataclass of fields declared
with :func:`F`, which records the allowed range or choices in the field's
metadata. This module owns, once for all trees:

* :func:`config_tree`: a tree's sections default to their own defaults; :func:`section` nests one;
* :func:`check_tree` (and :func:`check_section`, :func:`check_value`): refuse a bad value with
  :class:`ConfigError`, naming the field and its allowed range;
* :func:`apply_overrides`: dotted-key overrides (``{"warp.pitch": 2e-3}``), with
  types coerced from YAML/CLI strings;
* YAML and ``key=value`` parsing, flattening, and the plain-dict dump.

Each tree keeps only its own dataclasses and cross-field rules.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable
from dataclasses import field
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A config value or key is not allowed. The message names the field."""


def F(default, lo=None, hi=None, doc: str = "", choices=None, check: Callable | None = None):  # noqa: N802
    """A dataclass field with an allowed range [lo, hi], a set of choices, or its own ``check(path, value)``.

    A tuple-valued field whose name ends in ``_range`` must be a ``(low, high)`` pair with low < high;
    any other tuple must hold finite numbers, each within [lo, hi] when bounds are given.
    ``check`` returns the (possibly normalized) value or raises :class:`ConfigError`.
    """
    meta = {"lo": lo, "hi": hi, "doc": doc, "choices": choices, "check": check}
    return field(default=default, metadata=meta)


def section(factory: Callable[[], Any], doc: str = ""):
    """A nested section field: a fresh ``factory()`` per instance, with a doc saying what this one is for.

    Use it where one section class serves several places (a drive, a contact's softness); the class's field
    docs say what each value is, ``doc`` what this instance is and why its defaults are what they are.
    """
    return field(default_factory=factory, metadata={"doc": doc})


def config_tree(cls):
    """Make ``cls`` a config tree: a dataclass whose fields are its sections.

    A field annotated with a section's dataclass and given no default defaults to a fresh instance of
    that section, so each tree names every section and its class once; a field with its own default (such
    as ``env: dict = field(default_factory=dict)``) keeps it. A field with neither is refused at import.
    """
    hints = typing.get_type_hints(cls)
    for name in cls.__dict__.get("__annotations__", {}):
        if name in cls.__dict__:
            continue
        section = hints[name]
        if not (isinstance(section, type) and dataclasses.is_dataclass(section)):
            raise TypeError(f"{cls.__name__}.{name}: a config tree field needs a section dataclass or a default")
        setattr(cls, name, field(default_factory=section))
    return dataclasses.dataclass(cls)


def _bounds(lo, hi) -> str:
    return f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"


def _check_number(path: str, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{path}={value!r} must be a finite number in {_bounds(lo, hi)}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{path}={value!r} is out of range; allowed {_bounds(lo, hi)}")


def check_value(path: str, f: dataclasses.Field, value):
    """Check one field's value against its metadata; returns the value (normalized by ``check`` if given)."""
    meta = f.metadata
    if meta.get("check") is not None:
        return meta["check"](path, value)
    choices = meta.get("choices")
    if choices is not None:
        if value not in choices:
            raise ConfigError(f"{path}={value!r} is not allowed; choose one of {list(choices)}")
        return value
    lo, hi = meta.get("lo"), meta.get("hi")
    if isinstance(value, tuple):
        if f.name.endswith("_range"):
            ok = len(value) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
            )
            if not ok or value[0] >= value[1]:
                raise ConfigError(f"{path}={value!r} must be a (low, high) pair of finite numbers with low < high")
            return value
        for i, v in enumerate(value):
            _check_number(f"{path}[{i}]", v, lo, hi)
        return value
    if isinstance(value, bool) or (lo is None and hi is None):
        return value
    _check_number(path, value, lo, hi)
    return value


def check_section(section, prefix: str) -> None:
    """Check every field of ``section``, named ``prefix.field``, and of its nested sections (``prefix.sub.field``)."""
    for f in dataclasses.fields(section):
        value = getattr(section, f.name)
        if dataclasses.is_dataclass(value):
            check_section(value, f"{prefix}.{f.name}")
            continue
        new = check_value(f"{prefix}.{f.name}", f, value)
        if new is not value:
            setattr(section, f.name, new)


def check_tree(cfg) -> None:
    """Check every field of every dataclass section of ``cfg`` (non-dataclass sections are left alone)."""
    for sec in dataclasses.fields(cfg):
        sub = getattr(cfg, sec.name)
        if dataclasses.is_dataclass(sub):
            check_section(sub, sec.name)


_TYPES = {"int": int, "float": float, "bool": bool, "str": str, "tuple": tuple}


def coerce(path: str, f: dataclasses.Field, value):
    """Convert a YAML/CLI value to the field's declared type, or raise :class:`ConfigError`."""
    typ = _TYPES.get(f.type, f.type) if isinstance(f.type, str) else f.type
    if typ is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path} must be a list, got {value!r}")
        try:
            return tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise ConfigError(f"{path} must be a list of numbers, got {value!r}") from None
    if typ is bool:
        if isinstance(value, str):
            if value.lower() in ("true", "1", "yes"):
                return True
            if value.lower() in ("false", "0", "no"):
                return False
        if not isinstance(value, bool):
            raise ConfigError(f"{path} must be true or false, got {value!r}")
        return value
    if typ is int:
        if isinstance(value, str):
            value = yaml.safe_load(value)
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{path} must be an integer, got {value!r}")
        return value
    if typ is float:
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise ConfigError(f"{path} must be a number, got {value!r}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path} must be a number, got {value!r}")
        return float(value)
    if typ is str:
        return str(value)
    return value


def flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` → ``{"a.b": 1}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def apply_overrides(cfg, overrides: dict[str, Any]):
    """Apply dotted-key overrides (``{"warp.pitch": 2e-3}``) to a dataclass tree, in place."""
    for key, value in flatten(overrides).items():
        parts = key.split(".")
        obj = cfg
        for i, part in enumerate(parts):
            names = {f.name: f for f in dataclasses.fields(obj)}
            if part not in names:
                where = ".".join(parts[:i]) or "top level"
                raise ConfigError(f"unknown config key {key!r}: {where} has {sorted(names)}")
            f = names[part]
            if i == len(parts) - 1:
                if dataclasses.is_dataclass(getattr(obj, part)):
                    raise ConfigError(f"config key {key!r} is a section, give its fields")
                setattr(obj, part, coerce(key, f, value))
            else:
                obj = getattr(obj, part)
                if not dataclasses.is_dataclass(obj):
                    raise ConfigError(f"unknown config key {key!r}: {'.'.join(parts[: i + 1])} is not a section")
    return cfg


def load_yaml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    data = yaml.safe_load(p.read_text()) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(p)!r} must hold a mapping at top level")
    return data


def parse_kv(items: list[str]) -> dict[str, Any]:
    """Parse ``key=value`` command-line overrides; values are read as YAML scalars."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key=value")
        k, v = item.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def overrides_from(config: str | Path | dict | None, what: str) -> dict[str, Any]:
    """The override mapping given as a YAML path, a dict or None (``what`` names the argument in errors)."""
    if config is None:
        return {}
    if isinstance(config, (str, Path)):
        return load_yaml(config)
    if isinstance(config, dict):
        return config
    raise ConfigError(f"{what} must be a path or a dict, got {type(config).__name__}")


def plain(value):
    """``value`` with each tuple, also one inside a dict or a tuple, as a list (for YAML and JSON)."""
    if isinstance(value, tuple):
        return [plain(x) for x in value]
    if isinstance(value, dict):
        return {k: plain(x) for k, x in value.items()}
    return value


def to_dict(cfg) -> dict[str, Any]:
    """A dataclass tree as plain nested dicts and lists (for YAML/JSON)."""
    return plain(dataclasses.asdict(cfg))


__all__ = [
    "F",
    "ConfigError",
    "apply_overrides",
    "check_section",
    "check_tree",
    "check_value",
    "coerce",
    "config_tree",
    "flatten",
    "load_yaml",
    "overrides_from",
    "parse_kv",
    "plain",
    "section",
    "to_dict",
]
