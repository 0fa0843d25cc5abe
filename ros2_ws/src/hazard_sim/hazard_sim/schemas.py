"""Schemas for the files a user may hand the tools, derived from the settings' own declarations.

Every file format (settings, Q-table metadata, checkpoint records, benchmark cell caches, run
configs) is read through one pydantic (v2) model in *strict* mode: a bool is not a number,
``32.7`` is not an int, ``NaN`` / ``Infinity`` are not finite, unknown fields are refused and
a huge int (``10**400``) is out of range rather than an ``OverflowError``. The models are not
written by hand: :func:`dataclass_model` builds one from a frozen dataclass, taking

* the types from the dataclass's annotations (``bool``, ``int``, ``float``, ``str``, nested
  dataclasses),
* the ranges and choices from the field's :class:`hazard_sim.scenario.Setting` declaration
  (``metadata["setting"]``, the scenario) or its ``choices`` metadata (the learner), and
* every other rule from the dataclass itself: after the types are checked the dataclass is
  built, so its ``__post_init__`` (e.g. ``LearnerConfig``'s ``alpha in (0, 1]``) is the one
  copy of those ranges; its ``ValueError`` is reported at that field's place in the file.

Every failure is a :class:`SchemaError` (a ``ValueError``, so the tools' one error path,
:mod:`hazard_sim.clierrors`, prints it as one line): ``<file>: <field.path>: <what is wrong>``.
This module imports no engine module at load time except the scenario's declarations.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
import typing
from typing import Annotated, Any, Literal

from pydantic import (BaseModel, ConfigDict, Field, PrivateAttr, StrictBool, StrictInt, StrictStr,
                      ValidationError, create_model, model_validator)

# strict types; unknown fields refused; no NaN / Infinity unless a field says so
STRICT = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)
# free-form records inside a document (e.g. a settings group's search notes): extra allowed
OPEN = ConfigDict(strict=True, extra="allow", allow_inf_nan=False)

MAX_JSON_BYTES = 64 << 20  # a JSON document the tools read (settings, caches, configs)
FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
NonNegInt = Annotated[StrictInt, Field(ge=0)]


class SchemaError(ValueError):
    """A document does not match its schema; the message names the file and the field."""


# --- reading JSON ---------------------------------------------------------------------------------
def _no_constant(name: str):
    raise ValueError(f"{name} is not a finite number")


def parse_json(text: str | bytes, source: str, allow_nan: bool = False) -> Any:
    """``text`` as JSON, or :class:`SchemaError` naming ``source``: not JSON, ``NaN`` /
    ``Infinity`` (unless ``allow_nan``; the tools write NaN only for undefined means), nesting
    too deep, an integer of more than 4300 digits."""
    try:
        if allow_nan:
            return json.loads(text)
        return json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise SchemaError(f"{source}: not a valid document (nested too deeply)") from None
    except UnicodeDecodeError as exc:
        raise SchemaError(f"{source}: not UTF-8 text ({exc.reason})") from None
    except ValueError as exc:  # JSONDecodeError, the constants above, int digit limit
        raise SchemaError(f"{source}: not valid JSON ({exc})") from None


def read_json(path: str | os.PathLike, what: str = "file", allow_nan: bool = False) -> Any:
    """Read and parse a JSON file (bounded to :data:`MAX_JSON_BYTES`); every failure, OS
    errors included, is a :class:`SchemaError` naming ``path``."""
    from .fileio import read_bounded
    data = read_bounded(path, MAX_JSON_BYTES, what, SchemaError, f"not a {what}")
    return parse_json(data, str(path), allow_nan)


# --- errors ---------------------------------------------------------------------------------------
def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def describe(exc: ValidationError, limit: int = 3) -> str:
    """``field.path: message (got value)``, for the first ``limit`` errors."""
    parts = []
    errors = sorted(exc.errors(include_url=False),  # a misspelt field explains a missing one
                    key=lambda e: e["type"] != "extra_forbidden")
    for err in errors[:limit]:
        loc = ".".join(str(p) for p in err["loc"])
        msg = re.sub(r" or instance of \w+", "", err["msg"].removeprefix("Value error, "))
        got = err.get("input")
        shown = "" if isinstance(got, (dict, list)) or err["type"] in ("missing", "value_error") \
            else f" (got {_short(got)})"
        parts.append(f"{loc}: {msg}{shown}" if loc else f"{msg}{shown}")
    more = exc.error_count() - limit
    return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")


def validate(model: type[BaseModel], data: Any, source: str, what: str = "") -> Any:
    """``model`` validated from ``data`` (a JSON value), or :class:`SchemaError` naming
    ``source`` (and ``what`` the document is) and the field."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        prefix = f"{source}: " + (f"not a valid {what}: " if what else "")
        raise SchemaError(prefix + describe(exc)) from None
    except RecursionError:
        raise SchemaError(f"{source}: not a valid document (nested too deeply)") from None


# --- models derived from dataclasses -------------------------------------------------------------
class DataclassDoc(BaseModel):
    """A document that builds a frozen dataclass (``value()``); see :func:`dataclass_model`."""

    model_config = STRICT
    __target__: typing.ClassVar[type]
    _value: Any = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _build(self):
        kwargs = {}
        for name in type(self).model_fields:
            v = getattr(self, name)
            kwargs[name] = v.value() if isinstance(v, DataclassDoc) else \
                (tuple(v) if isinstance(v, list) else v)
        # the dataclass's own rules (ranges, cross-field checks): ValueError -> this location
        self._value = type(self).__target__(**kwargs)
        return self

    def value(self):
        """The dataclass instance this document describes."""
        return self._value


def setting_type(setting) -> Any:
    """The strict pydantic type of a :class:`hazard_sim.scenario.Setting` (its kind, range and
    choices)."""
    kind = setting.kind
    if kind is bool:
        return StrictBool
    if kind is str:
        return Literal[setting.choices] if setting.choices else StrictStr  # type: ignore[valid-type]
    bounds: dict[str, Any] = {}
    if setting.low is not None:
        bounds["ge"] = int(setting.low) if kind is int else float(setting.low)
    if setting.high is not None:
        bounds["le"] = int(setting.high) if kind is int else float(setting.high)
    if kind is int:
        return Annotated[StrictInt, Field(**bounds)]
    return Annotated[float, Field(strict=True, allow_inf_nan=False, **bounds)]


def _field_type(cls, f: dataclasses.Field, hint: Any, required: bool) -> Any:
    if "setting" in f.metadata:
        from .scenario import Setting
        return setting_type(Setting(name=f.name, **f.metadata["setting"]))
    if "choices" in f.metadata:
        return Literal[tuple(f.metadata["choices"])]  # type: ignore[valid-type]
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return dataclass_model(hint, required=required)
    simple = {bool: StrictBool, int: StrictInt, float: FiniteFloat, str: StrictStr}
    if hint in simple:
        return simple[hint]
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (tuple, list) and args:  # tuple[X, ...] / list[X]: a JSON list of X
        item: Any = simple.get(args[0], Any)
        return list[item]  # type: ignore[valid-type]  # (the dataclass gets a tuple of them)
    if hint in (tuple, list):
        return list[Any]
    # anything else (a union, a mapping): JSON as it is; the dataclass's own checks decide
    return Any


_MODELS: dict = {}


def dataclass_model(cls: type, required: bool = False, overrides: dict | None = None,
                    name: str | None = None) -> type[DataclassDoc]:
    """A strict pydantic model of the frozen dataclass ``cls`` (see the module docstring).

    ``required``: every field must be in the document (the tools write them all; a missing
    one must not silently take a default that may differ from the writer's), nested
    dataclasses too; else a missing field takes the dataclass's default. ``overrides``:
    ``{field: type}`` for fields whose annotation says too little (a bare ``tuple``)."""
    key = (cls, required, tuple(sorted((overrides or {}).items(), key=lambda kv: kv[0])), name)
    try:
        return _MODELS[key]
    except (KeyError, TypeError):
        pass
    hints = typing.get_type_hints(cls)
    spec: dict[str, Any] = {}
    # fields the writer leaves out at their defaults (added after results were cached, so
    # older records keep their signatures): never required, a missing one is the default
    optional = set(getattr(cls, "OMITTED_AT_DEFAULT", ()))
    for f in dataclasses.fields(cls):
        t = (overrides or {}).get(f.name) or _field_type(cls, f, hints[f.name], required)
        factory: Any = f.default_factory
        default: Any = ... if required and f.name not in optional else (
            f.default if f.default is not dataclasses.MISSING else factory())
        if dataclasses.is_dataclass(default) and not isinstance(default, type):  # nested: validated
            spec[f.name] = (t, Field(default_factory=functools.partial(
                t.model_validate, dataclasses.asdict(default))))
            continue
        if isinstance(default, tuple):
            default = list(default)
        spec[f.name] = (t, default)
    model: Any = create_model(name or f"{cls.__name__}Doc", __base__=DataclassDoc, **spec)
    model.__target__ = cls
    try:
        _MODELS[key] = model
    except TypeError:  # pragma: no cover - an unhashable override type
        pass
    return model
