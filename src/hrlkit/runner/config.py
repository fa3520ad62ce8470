"""Resolve an experiment's config: defaults ← ``--config FILE.toml`` ← ``--set key=value``.

Keys may be dotted (``noise.scale=0.5``) to reach fields of nested config models. Values given on
the command line are parsed by the field's type: a string field takes the text as it is; any other
field reads it as a TOML value (``3``, ``0.5``, ``true``, ``[1, 2]``, ``"text"``), and a list field
also accepts comma-separated items (``a,b,c``). Every mistake becomes a one-line
:class:`~hrlkit.errors.ConfigError` that names the field and what is allowed.
"""

from __future__ import annotations

import difflib
import json
import os
import tomllib
import types
import typing
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from hrlkit.errors import ConfigError

_UNSET = object()


def _model_of(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model a field holds, if it holds one (also through ``Model | None``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        models = [a for a in typing.get_args(annotation) if _model_of(a) is not None]
        if len(models) == 1:
            return _model_of(models[0])
    return None


def iter_fields(model: type[BaseModel], prefix: str = "") -> Iterator[tuple[str, FieldInfo]]:
    """Every leaf field of ``model`` as (dotted key, field info), nested models expanded."""
    for name, info in model.model_fields.items():
        nested = _model_of(info.annotation)
        if nested is not None:
            yield from iter_fields(nested, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", info


def _dict_value(annotation: Any) -> Any:
    """The value type of a ``dict[str, X]`` field (also through ``... | None``), else None."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        found = [_dict_value(a) for a in typing.get_args(annotation) if a is not type(None)]
        return found[0] if len(found) == 1 else None
    if typing.get_origin(annotation) is dict:
        return typing.get_args(annotation)[1]
    return None


def _unknown(model: type[BaseModel], key: str, source: str) -> ConfigError:
    known = [k for k, _ in iter_fields(model)]
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return ConfigError(
        f"unknown config field '{key}' in {source}; {hint}`hrlkit run NAME --help` lists the fields"
    )


def _field(model: type[BaseModel], key: str, source: str) -> FieldInfo:
    """The field a dotted key names; a ConfigError with a suggestion if there is none.

    A key one part past a ``dict[str, X]`` field (``cooling.Root``) names an entry of it; when
    the field's default is a non-empty dict, only its keys are entries.
    """
    current: type[BaseModel] | None = model
    info: FieldInfo | None = None
    parts = key.split(".")
    for i, part in enumerate(parts):
        if current is None and info is not None and i == len(parts) - 1:
            value_type = _dict_value(info.annotation)
            if value_type is not None:
                default = info.get_default(call_default_factory=True)
                if isinstance(default, dict) and default and part not in default:
                    field_key = ".".join(parts[:-1])
                    raise ConfigError(
                        f"'{part}' is not an entry of config field '{field_key}' (in {source}); "
                        f"its entries are {', '.join(map(str, default))}"
                    )
                return FieldInfo.from_annotation(value_type)
        if current is None or part not in current.model_fields:
            raise _unknown(model, key, source)
        info = current.model_fields[part]
        current = _model_of(info.annotation)
    assert info is not None
    return info


def _dict_default(model: type[BaseModel], key: str) -> dict[str, Any] | None:
    """The default of the dict field that ``key`` (``field.entry``) reaches into, if it does."""
    *parents, _ = key.split(".")
    current: type[BaseModel] | None = model
    info: FieldInfo | None = None
    for part in parents:
        if current is None or part not in current.model_fields:
            return None
        info = current.model_fields[part]
        current = _model_of(info.annotation)
    if info is None or current is not None or _dict_value(info.annotation) is None:
        return None
    default = info.get_default(call_default_factory=True)
    return json.loads(json.dumps(default)) if isinstance(default, dict) else {}


def _is_text(annotation: Any) -> bool:
    if annotation is str:
        return True
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return all(isinstance(a, str) for a in args)
    if origin in (typing.Union, types.UnionType):
        return any(_is_text(a) for a in args if a is not type(None))
    return False


def _is_list(annotation: Any) -> bool:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_is_list(a) for a in typing.get_args(annotation))
    return origin in (list, tuple, set, frozenset)


def _toml_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return _UNSET


def _parse_text(annotation: Any, text: str) -> Any:
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(members) == 1:
            annotation = members[0]
    if _is_text(annotation):
        return text
    if _is_list(annotation):
        value = _toml_value(text)
        if isinstance(value, list):
            return value
        args = [a for a in typing.get_args(annotation) if a is not Ellipsis]
        item_type = args[0] if len(args) == 1 else Any
        return [_parse_text(item_type, item.strip()) for item in text.split(",")]
    value = _toml_value(text)
    return text if value is _UNSET else value


def parse_value(info: FieldInfo, text: str) -> Any:
    """A command-line value read by its field's type (pydantic validates it afterwards)."""
    return _parse_text(info.annotation, text)


def parse_override(text: str) -> tuple[str, str]:
    """``key=value`` → (key, value); a ConfigError for anything else."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set expects key=value, got '{text}'; e.g. --set seeds=5")
    return key.strip(), value.strip()


def _check_keys(
    model: type[BaseModel], data: dict[str, Any], source: str, prefix: str = ""
) -> None:
    for key, value in data.items():
        info = _field(model, f"{prefix}{key}", source)
        nested = _model_of(info.annotation)
        if nested is not None and isinstance(value, dict):
            _check_keys(model, value, source, f"{prefix}{key}.")
        elif _dict_value(info.annotation) is not None and isinstance(value, dict):
            for entry in value:
                _field(model, f"{prefix}{key}.{entry}", source)
            # a table of some entries sets those and keeps the default of the others
            data[key] = {**(info.get_default(call_default_factory=True) or {}), **value}


def _set_dotted(
    data: dict[str, Any], key: str, value: Any, dict_default: dict[str, Any] | None = None
) -> None:
    """Set ``data[a][b]... = value``; an entry of a dict field starts from the field's default
    (or the value already there), so that setting one entry keeps the others."""
    *parents, leaf = key.split(".")
    for i, part in enumerate(parents):
        child = data.get(part)
        if not isinstance(child, dict):
            last = i == len(parents) - 1
            child = dict(dict_default) if last and dict_default is not None else {}
            data[part] = child
        data = child
    data[leaf] = value


def _limits(info: FieldInfo) -> str:
    words = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}
    parts = [
        f"{sign} {getattr(m, bound)}"
        for m in info.metadata
        for bound, sign in words.items()
        if getattr(m, bound, None) is not None
    ]
    return " and ".join(parts)


def describe_type(info: FieldInfo) -> str:
    """A short human name for a field's type, e.g. ``int >= 1`` or ``'a' | 'b'``."""
    annotation = info.annotation
    if typing.get_origin(annotation) is typing.Literal:
        text = " | ".join(repr(a) for a in typing.get_args(annotation))
    elif isinstance(annotation, type) and typing.get_origin(annotation) is None:
        text = annotation.__name__
    else:
        text = str(annotation).replace("typing.", "")
    limits = _limits(info)
    return f"{text} {limits}" if limits else text


def _validation_message(
    model: type[BaseModel], error: ValidationError, sources: dict[str, str]
) -> str:
    first = error.errors()[0]
    raised = first.get("ctx", {}).get("error")
    if isinstance(raised, ConfigError) and not first["loc"]:
        return str(raised)  # a check across fields words its own message
    key = ".".join(str(part) for part in first["loc"])
    source = sources.get(key, "the config")
    field_key = ".".join(str(p) for p in first["loc"] if not isinstance(p, int))
    try:
        info = _field(model, field_key, source)
        allowed = f"; allowed: {describe_type(info)}"
    except ConfigError:
        allowed = ""
    value = json.dumps(first.get("input"), default=str)
    return (
        f"invalid value {value} for config field '{key}' (from {source}): {first['msg']}{allowed}"
    )


Model = TypeVar("Model", bound=BaseModel)


def resolve_config(
    config_cls: type[Model],
    config_file: Path | None = None,
    overrides: Iterable[str] = (),
    base: dict[str, Any] | None = None,
) -> Model:
    """The validated config: ``base`` (the defaults if None) ← TOML file ← ``key=value`` list."""
    data: dict[str, Any] = json.loads(json.dumps(base)) if base is not None else {}
    sources: dict[str, str] = {}
    if config_file is not None:
        source = str(config_file)
        try:
            from_file = tomllib.loads(Path(config_file).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"cannot read --config {config_file}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"--config {config_file} is not valid TOML: {exc}") from None
        _check_keys(config_cls, from_file, source)
        for key, _ in iter_fields(config_cls):
            sources[key] = source
        _merge(data, from_file)
    for text in overrides:
        key, raw = parse_override(text)
        info = _field(config_cls, key, f"--set {text}")
        if _model_of(info.annotation) is not None:
            raise ConfigError(f"'{key}' is a group of fields; set one of them, e.g. {key}.NAME=...")
        _set_dotted(data, key, parse_value(info, raw), _dict_default(config_cls, key))
        sources[key] = f"--set {text}"
    try:
        return config_cls.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_validation_message(config_cls, exc, sources)) from None


def _merge(into: dict[str, Any], new: dict[str, Any]) -> None:
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value


def config_differences(saved: dict[str, Any], given: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two ``model_dump(mode="json")`` dicts."""
    keys = sorted(set(saved) | set(given))
    out: list[str] = []
    for key in keys:
        a, b = saved.get(key), given.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += config_differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}")
    return out


MAX_TASKS = 10_000
"""A run of more tasks is refused unless asked for (``--yes``): a slip in ``--seeds`` should not
start a run of hours."""


def check_backend(backend: str, address: str | None) -> None:
    """A ConfigError for an unknown backend, ``--address`` without Ray, or Ray not installed."""
    import importlib.util

    if backend not in ("local", "ray"):
        raise ConfigError(f"unknown --backend '{backend}'; use local or ray")
    if address is not None and backend != "ray":
        raise ConfigError("--address is for --backend ray; drop it or add --backend ray")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError(
            "--backend ray needs Ray, which is not installed; pip install 'hrlkit[ray]'"
        )


def check_out(out: Path) -> None:
    """A ConfigError if a run directory cannot be created at ``out``: under a file, or where
    the nearest existing parent is not writable (a read-only or virtual file system)."""
    parent = Path(out).absolute()
    while not parent.exists():
        parent = parent.parent
    if parent == Path(out).absolute():
        return  # an existing path: the runner checks that it is an empty directory
    if not parent.is_dir():
        raise ConfigError(f"--out {out} is under {parent}, which is a file; choose another --out")
    virtual = any(parent.resolve().is_relative_to(root) for root in ("/proc", "/sys"))
    if virtual or not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(
            f"--out {out}: cannot create directories in {parent}; choose another --out"
        )


def check_size(n_tasks: int, yes: bool, limit: int = MAX_TASKS) -> None:
    """Refuse a run of more than ``limit`` tasks unless ``yes``: each task writes two files (and
    a checkpoint while it runs), so a mistyped ``--seeds`` could fill a disk."""
    if n_tasks > limit and not yes:
        raise ConfigError(
            f"this run has {n_tasks:,} tasks (≈ {2 * n_tasks:,} files in its run directory), "
            f"more than {limit:,}; lower --seeds or the systems, or pass --yes to run it anyway"
        )
