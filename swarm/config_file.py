"""Configuration files, all loaded one way: TOML (or JSON) validated by a pydantic schema.

A file format is a :class:`FileSchema` subclass (a pydantic model) that mirrors the file
field for field, units in the names. :func:`load_file` reads the file (``tomllib``, or
``json`` for a ``.json`` name), validates it into the schema and returns the model; the
caller turns that into the frozen dataclasses the rest of the code uses. Checks that a
schema cannot express (one section against another) are made by the caller, which
reports them with :func:`fail` in the same form.

Guaranteed:

- Every problem is one :class:`~swarm.errors.ConfigError` on one line, naming the file
  and the field path the user wrote, ``corridor.toml: robots[2].x_m: must be a number,
  got "a"``; when a file has several problems the first is named and the others counted.
- Unknown keys are refused (they are usually typos), with the allowed names.
- Values are not coerced: a string is not a number and a boolean is not a number; the
  one conversion is an integer where a float is expected. Numbers are finite.
- An unreadable file, bytes that are not UTF-8 and text that is not TOML (or JSON) are
  each a ``ConfigError`` too, never a traceback.

Not guaranteed: the order in which several problems of one file are found.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import (
    Annotated,
    Any,
    Literal,
    NoReturn,
    TypeGuard,
    TypeVar,
    Union,
    get_args,
    get_origin,
)

from pydantic import BaseModel, ConfigDict, ValidationError

from swarm.errors import ConfigError

__all__ = ["FileSchema", "fail", "load_file", "parse_data", "parse_text"]


class FileSchema(BaseModel):
    """Base of every file schema: frozen, strict, finite numbers, no unknown keys."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


S = TypeVar("S", bound=FileSchema)


def load_file(path: str | Path, schema: type[S], *, kind: str) -> S:
    """Read and validate the ``kind`` file (``"scene"``, ...) at ``path``."""
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        fail(source, "", f"cannot read {kind} file: {exc.strerror or exc}")
    return parse_text(raw, schema, source, json_format=source.lower().endswith(".json"))


def parse_text(text: str | bytes, schema: type[S], source: str, *, json_format: bool = False) -> S:
    """Validate TOML (or JSON) ``text`` read from ``source``."""
    kind = "JSON" if json_format else "TOML"
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        data = json.loads(text) if json_format else tomllib.loads(text)
    except UnicodeDecodeError:
        fail(source, "", f"not valid {kind}: not UTF-8 text")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        fail(source, "", f"not valid {kind}: {exc}")
    if not isinstance(data, dict):
        fail(source, "", "the top level must be a table")
    return parse_data(data, schema, source)


def parse_data(data: Mapping[str, object], schema: type[S], source: str) -> S:
    """Validate already-decoded data, as if read from ``source``."""
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        first = _first(schema, errors)
        error = _Error(
            first["type"], first["loc"], first.get("ctx", {}), first["input"], first["msg"]
        )
        path, problem = _describe(schema, error)
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        fail(source, path, problem + more)


def _first(schema: type[FileSchema], errors: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The error to name: the first, but for an array checked against the scalar member of
    a scalar-or-array union (a sweep's axis), or a scalar against its array member (for
    ``[2, 1]`` as ``int | list[int]``, the problem is element 1, not "must be an integer")."""
    for error in errors:
        loc = error["loc"]
        tag = loc[-1] if loc else None
        if not isinstance(tag, str):
            return error
        _, parent = _locate(schema, loc[:-1])
        if _scalar_or_array(parent, tag) is None:
            return error
        if tag.startswith("list[") == isinstance(error["input"], list):
            return error
    return errors[0]


def fail(source: str, path: str, problem: str) -> NoReturn:
    """Raise the one-line ``ConfigError`` for ``problem`` at field ``path`` of ``source``."""
    raise ConfigError(f"{source}: {path}: {problem}" if path else f"{source}: {problem}")


# --- turning a pydantic error into the user's words ----------------------------------------

_MUST_BE = {
    "float_type": "must be a number",
    "int_type": "must be an integer",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
    "finite_number": "must be finite",
    "model_type": "must be a table",
    "model_attributes_type": "must be a table",
    "dict_type": "must be a table",
    "list_type": "must be an array",
    "tuple_type": "must be an array",
}
_BOUNDS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}


@dataclass(frozen=True, slots=True)
class _Error:
    """The parts of one pydantic error that a message needs."""

    kind: str
    loc: tuple[int | str, ...]
    ctx: Mapping[str, object]
    value: object
    msg: str


def _describe(schema: type[FileSchema], error: _Error) -> tuple[str, str]:
    """The field path as the user wrote it, and the problem in plain words."""
    kind, loc, ctx = error.kind, error.loc, error.ctx
    path, _ = _locate(schema, loc)
    got = f", got {_show(error.value)}"
    if kind == "missing":
        return path, "missing"
    if kind == "extra_forbidden":
        _, parent = _locate(schema, loc[:-1])
        allowed = ", ".join(sorted(parent.model_fields)) if _is_schema(parent) else "none"
        return path, f"unknown field (allowed: {allowed})"
    if kind in ("union_tag_not_found", "union_tag_invalid"):
        name = str(ctx["discriminator"]).strip("'")
        if kind == "union_tag_not_found":
            return _join(path, name), "missing"
        tag = error.value.get(name) if isinstance(error.value, dict) else ctx["tag"]
        return _join(path, name), f"must be {_alternatives(ctx['expected_tags'])}, got {_show(tag)}"
    if kind == "literal_error":
        return path, f"must be {_alternatives(ctx['expected'])}{got}"
    if kind in ("value_error", "assertion_error"):
        return path, str(ctx["error"])
    if kind in _BOUNDS:
        key, sign = _BOUNDS[kind]
        return path, f"must be {sign} {_number(ctx[key])}{got}"
    if kind in _MUST_BE:
        return path, _MUST_BE[kind] + got
    return path, f"{error.msg[:1].lower()}{error.msg[1:]}{got}"


def _locate(schema: type[FileSchema], loc: tuple[int | str, ...]) -> tuple[str, object]:
    """The user's field path for a pydantic ``loc``, and the type found there.

    ``loc`` names the member of a tagged union (``obstacles[0]`` may be a ``circle``);
    the user never wrote that, so it is left out.
    """
    path, node = "", _bare(schema)
    for item in loc:
        member = _tagged_member(node, item) or _scalar_or_array(node, item)
        if member is not None:
            node = member
            continue
        if isinstance(item, int):
            path += f"[{item}]"
        else:
            path = _join(path, item)
        node = _bare(_child(node, item))
    return path, node


def _child(node: object, item: int | str) -> object:
    if _is_schema(node) and isinstance(item, str) and item in node.model_fields:
        return node.model_fields[item].annotation
    args = get_args(node)
    if get_origin(node) in (list, tuple) and args:
        return args[0]
    if get_origin(node) is dict and len(args) == 2:
        return args[1]
    return None


def _tagged_member(node: object, tag: int | str) -> type[BaseModel] | None:
    if get_origin(node) not in (Union, types.UnionType) or not isinstance(tag, str):
        return None
    for member in get_args(node):
        if _is_schema(member) and any(
            get_origin(f.annotation) is Literal and tag in get_args(f.annotation)
            for f in member.model_fields.values()
        ):
            return member
    return None


def _scalar_or_array(node: object, tag: int | str) -> object | None:
    """The member ``tag`` names of a union of one scalar type and one ``list`` of it (a
    sweep's axis): pydantic names it ``constrained-int`` or ``list[constrained-int]``."""
    if get_origin(node) not in (Union, types.UnionType) or not isinstance(tag, str):
        return None
    members = [_bare(m) for m in get_args(node)]
    arrays = [m for m in members if get_origin(m) is list]
    scalars = [m for m in members if get_origin(m) is not list]
    if len(arrays) != 1 or len(scalars) != 1:
        return None
    return arrays[0] if tag.startswith("list[") else scalars[0]


def _bare(node: object) -> object:
    """``node`` without ``Annotated`` metadata or an ``Optional``."""
    while True:
        if get_origin(node) is Annotated:
            node = get_args(node)[0]
        elif get_origin(node) in (Union, types.UnionType) and type(None) in get_args(node):
            rest = [a for a in get_args(node) if a is not type(None)]
            if len(rest) != 1:
                return node
            node = rest[0]
        else:
            return node


def _is_schema(node: object) -> TypeGuard[type[BaseModel]]:
    return isinstance(node, type) and issubclass(node, BaseModel)


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _alternatives(expected: object) -> str:
    """``"'a', 'b'"`` or ``"'a' or 'b'"`` (pydantic's words) as ``"a" or "b"``."""
    names = re.findall(r"'([^']*)'", str(expected))
    return " or ".join(json.dumps(n) for n in names) if names else str(expected)


def _show(value: object) -> str:
    """``value`` as the user wrote it in the file (TOML notation)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return str(value)


def _number(bound: object) -> str:
    """A bound from a schema (``0.0``) as a reader writes it (``0``)."""
    if isinstance(bound, float) and math.isfinite(bound) and bound.is_integer():
        return str(int(bound))
    return str(bound)
