"""Strict configuration loading: YAML files and ``--set key.path=value`` overrides.

Configs are frozen pydantic models (:class:`ConfigModel`). :func:`from_dict` builds one
from a mapping and rejects unknown keys, wrongly typed values, NaN and infinities with a
message that names the dotted key path, so a typo never passes silently; every config file
has a JSON Schema (``mmtrack/configs/schemas/``, :mod:`mmtrack.configs.schemas`).
"""

from __future__ import annotations

import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mmtrack.errors import ConfigError
from mmtrack.io.text import decode_text, load_yaml_text, read_at_most, yaml_problem

M = TypeVar("M", bound=BaseModel)
Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]


def load_yaml(path: Path) -> Any:
    """Read a YAML file, turning parse and read failures into :class:`ConfigError`."""
    try:
        text = decode_text(read_at_most(Path(path), "config"), str(path))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from exc
    try:
        return load_yaml_text(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({yaml_problem(exc)})") from exc


class ConfigModel(BaseModel):
    """Base of every config: frozen, strict types (no ``"3"`` for 3, no ``true`` for 1), NaN
    and infinities refused, unknown keys errors. Each config documents its units."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


def _tuples(value: Any) -> Any:
    """YAML lists as tuples (configs hold immutable sequences)."""
    if isinstance(value, Mapping):
        return {k: _tuples(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return tuple(_tuples(v) for v in value)
    return value


def _message(cls: type[BaseModel], error: Any, where: str) -> str:
    """One pydantic error as a line naming the dotted key path."""
    path = ".".join(str(part) for part in (*([where] if where else []), *error["loc"]))
    if error["type"] == "extra_forbidden":
        return f"unknown config key '{path}' (allowed: {', '.join(_allowed(cls, error['loc']))})"
    text = str(error["msg"]).removeprefix("Value error, ")
    value = error.get("input")
    shown = "" if isinstance(value, Mapping) or value is None else f", got {_short(value)}"
    return f"{path or cls.__name__}: {text}{shown}"


def _short(value: Any) -> str:
    """``repr`` of a user's value, at most 60 characters (a 300-digit integer is not shown)."""
    text = f"{value:.6g}" if isinstance(value, int) and abs(value) > 10**15 else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _allowed(cls: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """The keys of the config section the unknown key ``loc`` was found in."""
    model: Any = cls
    for part in loc[:-1]:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        hint = field.annotation if field is not None else None
        for candidate in (hint, *typing.get_args(hint)):
            if isinstance(candidate, type) and issubclass(candidate, BaseModel):
                model = candidate
                break
            inner = typing.get_args(candidate)
            if inner and isinstance(inner[0], type) and issubclass(inner[0], BaseModel):
                model = inner[0]  # a tuple of sections (obstacles)
                break
    return sorted(model.model_fields)


def from_dict(cls: type[M], data: Mapping[str, Any] | None, where: str = "") -> M:
    """Build the config ``cls`` from ``data``, strictly: unknown keys, wrong types and values
    the config refuses raise :class:`ConfigError` naming the dotted key path."""
    try:
        return cls.model_validate(_tuples(dict(data or {})))
    except ValidationError as exc:
        raise ConfigError(_message(cls, exc.errors()[0], where)) from None


def to_dict(obj: Any) -> Any:
    """Plain (JSON/YAML-serializable) form of a config."""
    if isinstance(obj, BaseModel):
        return obj.model_dump(mode="json")
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def json_schema(cls: type[BaseModel], title: str) -> dict[str, Any]:
    """The JSON Schema of config ``cls`` as a YAML file of it is written (every key optional
    where the config has a default)."""
    schema = cls.model_json_schema(mode="validation")
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, **schema}


def apply_overrides(data: Mapping[str, Any] | None, overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` overrides (values parsed as YAML) to a nested mapping."""
    result: dict[str, Any] = _deep_copy(dict(data or {}))
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key.path=value, got {item!r}")
        try:
            value = load_yaml_text(raw) if raw.strip() else None
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {key}: cannot parse value {raw!r}") from exc
        node = result
        parts = key.strip().split(".")
        for part in parts[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, dict):
                raise ConfigError(f"--set {key}: '{part}' is not a section")
            node = child
        node[parts[-1]] = value
    return result


def merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """Recursive merge of mappings: ``top`` wins, sections merge key by key."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def load_layers(
    cls: type[M], files: Sequence[Path | None], overrides: Sequence[str], robot: str | None = None
) -> M:
    """Config ``cls`` from YAML files merged in order, then ``--set`` overrides, then ``--robot``."""
    data: dict[str, Any] = {}
    for path in files:
        if path is None:
            continue
        layer = load_yaml(path) or {}
        if not isinstance(layer, dict):
            raise ConfigError(f"{path}: a config file is a mapping")
        data = merge(data, layer)
    data = apply_overrides(data, overrides)
    if robot is not None:
        data["robot"] = robot
    return from_dict(cls, data)


def _deep_copy(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _deep_copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_deep_copy(v) for v in data]
    return data
