"""Dataclass configs: load from TOML, override from the command line, validate.

A config is a (frozen) dataclass whose fields have defaults and type hints; nested
dataclasses become TOML tables. ``load_config(RunConfig, "run.toml", ["simulate.episodes=5"])``
reads the file, applies ``key=value`` overrides (dotted keys reach nested tables)
and builds the dataclass, whose ``__post_init__`` rejects invalid values. A table
that sets some keys of a nested config keeps that field's defaults for the others
(also when the field's default differs from the nested class's own defaults).
Unknown keys and values of the wrong type are errors that name the key; so are
non-finite floats (no setting means anything by ``inf`` or ``nan``) and negative seeds.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
import types
import typing
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A config file or override is invalid; the message names the key."""


RUNTIME: dict[str, Any] = {"runtime": True}
"""Field metadata of a setting that changes how a study runs, not what it computes
(executors, cluster addresses, vectorisation): no stage's cache key holds it
(:func:`stage_settings`). ``field(default=..., metadata=RUNTIME)``."""


def decides(*stages: str) -> dict[str, Any]:
    """Field metadata naming the stages of ``robopain run`` a study setting decides
    (:func:`stage_settings`). ``field(default=..., metadata=decides("detector"))``; a field
    without it decides every stage of its study."""
    return {"stages": stages}


def stage_settings(config: Any, stage: str) -> dict[str, Any]:
    """``{field: value}`` of the fields of study config ``config`` (a dataclass) that decide
    stage ``stage``: those whose :func:`decides` names it and every field that names no
    stage, so that a new setting can never be left out of a cache key by mistake.
    :data:`RUNTIME` fields are left out, at any depth of nested configs (set to their
    defaults there, so the key keeps its shape)."""
    return {
        f.name: without_runtime(getattr(config, f.name))
        for f in dataclasses.fields(config)
        if not f.metadata.get("runtime") and stage in f.metadata.get("stages", (stage,))
    }


def without_runtime(value: Any) -> Any:
    """``value`` (a config dataclass; anything else is returned as it is) with every
    :data:`RUNTIME` field, at any depth, at its default: what decides its results."""
    if not dataclasses.is_dataclass(value) or isinstance(value, type):
        return value
    changes = {}
    for f in dataclasses.fields(value):
        if f.metadata.get("runtime"):
            changes[f.name] = field_default(f)
        elif dataclasses.is_dataclass(getattr(value, f.name)):
            changes[f.name] = without_runtime(getattr(value, f.name))
    return dataclasses.replace(value, **changes) if changes else value


def load_config(cls: type[T], path: str | Path | None = None, overrides: list[str] | None = None) -> T:
    """Build ``cls`` from an optional TOML file and ``key=value`` overrides."""
    values = read_toml(path) if path is not None else {}
    return build(cls, apply_overrides(values, overrides or []))


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML config file as nested dicts; a missing or invalid file is a :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"config file {path} is not valid TOML: {error}") from error


def apply_overrides(values: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``values`` with each ``key=value`` override set (dotted keys reach nested tables)."""
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"override {item!r} must look like key=value (e.g. simulate.episodes=5)")
        set_dotted(values, key.strip(), _parse_value(raw.strip()))
    return values


def profile_path(name: str, package: str = "robopain.study") -> Path:
    """The TOML file ``name`` in ``package``'s ``profiles/`` folder."""
    return Path(str(resources.files(package).joinpath("profiles", name)))


ProfileFiles = str | dict[str, str] | None
"""What a profile is made of: one TOML file, a TOML file per top-level table (a study made
of studies), or None (the dataclass defaults)."""


@dataclasses.dataclass(frozen=True)
class Profiles(typing.Generic[T]):
    """A config class and its named profiles: the one loader of every study's config.

    ``files`` maps each profile name to its :data:`ProfileFiles`, found in ``package``'s
    ``profiles/`` folder. ``Profiles(DetectConfig, {"default": None, "paper":
    "detect-paper.toml"}).load("paper", None, ["passes=8"])`` reads the paper profile and
    sets ``passes``.
    """

    config_class: type[T]
    files: dict[str, ProfileFiles]
    package: str = "robopain.study"

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.files)

    def load(self, profile: str | None, path: str | Path | None, overrides: list[str]) -> T:
        """A named profile or a TOML file (not both; neither: the defaults), then ``key=value`` overrides."""
        if profile and path:
            raise ConfigError("give either --profile or --config, not both")
        if path is not None:
            values = read_toml(path)
        elif profile is None:
            values = {}
        elif profile not in self.files:
            raise ConfigError(
                f"unknown profile {profile!r}; choose one of {', '.join(self.files)} or pass --config FILE"
            )
        else:
            values = self._read(self.files[profile])
        return build(self.config_class, apply_overrides(values, overrides))

    def _read(self, files: ProfileFiles) -> dict[str, Any]:
        if files is None:
            return {}
        if isinstance(files, str):
            return read_toml(profile_path(files, self.package))
        return {table: read_toml(profile_path(name, self.package)) for table, name in files.items()}


def build(cls: type[T], values: dict[str, Any], prefix: str = "") -> T:
    """Construct dataclass ``cls`` from a (nested) dict, checking keys and types."""
    if not isinstance(values, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'} must be a table, got {values!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown config key {prefix + unknown[0]!r}; valid keys: {', '.join(prefix + k for k in fields)}"
        )
    kwargs = {}
    for name, value in values.items():
        default = field_default(fields[name])
        if isinstance(value, dict) and dataclasses.is_dataclass(default):
            value = _merge(dataclasses.asdict(default), value)  # a partial table keeps the field's other defaults
        kwargs[name] = _convert(hints[name], value, prefix + name)
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as error:
        raise ConfigError(f"invalid config{' ' + prefix.rstrip('.') if prefix else ''}: {error}") from error


def field_default(field: dataclasses.Field) -> Any:
    """A dataclass field's default value (its factory called), or None when it has none."""
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


def _merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``override``'s keys replacing (nested tables merging into) its own."""
    out = dict(base)
    for key, value in override.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def as_dict(config: Any) -> dict[str, Any]:
    """The config as plain TOML-compatible data (tuples become lists)."""
    return dataclasses.asdict(config)


def as_json_data(config: Any) -> Any:
    """A config (a dataclass, or plain data holding dataclasses) as it reads back from a
    JSON file (tuples become lists): compare settings recorded in a file with this, not
    with ``asdict``."""
    return json.loads(json.dumps(config, default=_dataclass_as_dict))


def _dataclass_as_dict(value: Any) -> dict[str, Any]:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    raise TypeError(f"{type(value).__name__} is not a config value")


def _convert(hint: Any, value: Any, key: str) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return build(hint, value, key + ".")
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(option, value, key)
            except ConfigError as error:
                errors.append(str(error))
        raise ConfigError(errors[0] if errors else f"{key}: invalid value {value!r}")
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise ConfigError(f"{key} must be one of {typing.get_args(hint)}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} must be a list, got {value!r}")
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{key}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{key} must have {len(args)} items, got {len(value)}")
        return tuple(_convert(a, v, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value) if abs(value) < 2**1023 else math.inf
    if hint in (int, float, str, bool):
        if not isinstance(value, hint) or (hint is int and isinstance(value, bool)):
            raise ConfigError(f"{key} must be {hint.__name__}, got {value!r}")
        if hint is float and not math.isfinite(value):
            raise ConfigError(f"{key} must be a finite number, got {value!r}")
        if hint is int and _is_seed(key) and not 0 <= value < 2**32:
            raise ConfigError(f"{key} is a seed: it must be an integer in [0, 2**32), got {value!r}")
        return value
    if hint is Any:
        return value
    raise ConfigError(f"{key}: unsupported config type {hint!r}")


def _is_seed(key: str) -> bool:
    """Whether dotted ``key`` names a seed (``seed``, ``...seed``, an item ``seeds[i]`` of a list):
    by convention every seed of a config is so named, and NumPy, torch and Gymnasium all take
    seeds in [0, 2**32)."""
    leaf = key.rsplit(".", 1)[-1]
    item = re.fullmatch(r"(.*)\[\d+\]", leaf)
    return item.group(1).endswith("seeds") if item else leaf.endswith("seed")


def _parse_value(raw: str) -> Any:
    """Parse an override's value as a TOML value; bare words are strings."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def set_dotted(values: dict[str, Any], key: str, value: Any) -> None:
    """Set ``values[a][b][c] = value`` for ``key`` ``a.b.c`` (making missing tables)."""
    *parents, leaf = key.split(".")
    node = values
    for part in parents:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"override {key!r}: {part!r} is not a table")
    node[leaf] = value
