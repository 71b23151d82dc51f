"""Read, validate and write scenario TOML files.

:func:`load_scenario` and :func:`load_scenario_text` raise
:class:`~magbearing.scenario.base.ScenarioError` with a one-line message for
every bad input (missing file, TOML syntax, unknown key, wrong type, out of
range). :func:`dump_scenario` writes TOML text that loads back to an equal
scenario.
"""

from __future__ import annotations

import math
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union

from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from magbearing.params.base import ParameterError, unknown_key_message
from magbearing.scenario.base import ScenarioError, ScenarioHeader, ScenarioProblem

__all__ = ["dump_scenario", "load_scenario", "load_scenario_text", "scenario_from_dict",
           "validation_error_message"]


# ----------------------------------------------------------------------------- loading
def load_scenario(path: str | Path) -> ScenarioHeader:
    """Read and validate a scenario TOML file."""
    return load_scenario_text(read_toml_text(path, "scenario file"), source=str(path),
                              base_dir=Path(path).resolve().parent)


def read_toml_text(path: str | Path, what: str = "file") -> str:
    """The text of a TOML file, or a one-line :class:`ScenarioError`: missing, a folder,
    not a regular file, larger than MAX_FILE_BYTES, binary (a NUL byte) or not UTF-8."""
    path = Path(path)
    try:
        if path.is_dir():
            raise ScenarioError(f"{path}: is a folder; allowed: a {what} (TOML text)")
        if path.exists() and not path.is_file():
            raise ScenarioError(f"{path}: is not a regular file; allowed: a {what} (TOML text)")
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: {what} not found") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: larger than {MAX_FILE_BYTES // 1024} KiB; allowed: a "
                            f"{what} of at most {MAX_FILE_BYTES // 1024} KiB")
    nul = raw.find(b"\0")
    if nul >= 0:
        raise ScenarioError(f"{path}: binary data (a NUL byte at byte {nul}); allowed: a "
                            f"{what} (TOML text)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}); "
                            f"allowed: a {what} (TOML text)") from None


def load_scenario_text(text: str, source: str = "<string>", *,
                       base_dir: str | Path | None = None) -> ScenarioHeader:
    """Parse and validate scenario TOML text; ``source`` names it in syntax errors.
    ``base_dir``: the folder that relative paths in the scenario start from (a kit's
    validators read it from the validation context); default the folder of ``source``
    when that is a file, else the working directory."""
    if base_dir is None and source != "<string>" and Path(source).is_file():
        base_dir = Path(source).resolve().parent
    return scenario_from_dict(parse_toml(text, source), base_dir=base_dir)


def parse_toml(text: str, source: str = "<string>") -> dict[str, Any]:
    """TOML text -> a mapping within the limits of :func:`check_limits`, or a one-line
    :class:`ScenarioError` (syntax, nesting too deep for the parser, an integer too long)."""
    if len(text) > MAX_FILE_BYTES:
        raise ScenarioError(f"{source}: {len(text)} characters; allowed: at most "
                            f"{MAX_FILE_BYTES} characters of TOML")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = _shorten(" ".join(str(exc).split()), 160)
        if "line" not in msg:
            msg += f" (at line {max(1, text.count(chr(10)) + (not text.endswith(chr(10))))})"
        raise ScenarioError(f"{source}: invalid TOML: {msg}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: invalid TOML: arrays or inline tables nested too deeply "
                            f"to parse; allowed: at most {MAX_DEPTH} levels") from None
    except ValueError as exc:        # an integer of more digits than Python converts
        digits = re.search(r"value has (\d+) digits", str(exc))
        what = f"an integer of {digits.group(1)} digits" if digits else _shorten(str(exc), 80)
        raise ScenarioError(f"{source}: invalid TOML: {what}; allowed: integers of at most "
                            f"{MAX_INT_DIGITS} digits (64-bit)") from None
    check_limits(data)
    return data


MAX_FILE_BYTES = 1 << 20
"""Largest scenario or study file [bytes] (1 MiB; the shipped ones are below 4 KiB)."""
MAX_DEPTH = 8
"""Deepest nesting of tables and arrays in a scenario (the schemas need 4)."""
MAX_ARRAY = 4096
"""Most entries of one array (the longest in a schema: a table of 4097 schedule points is
computed, never written; the longest written arrays hold a few dozen values)."""
MAX_STRING = 4096
"""Longest string value [characters]."""
MAX_KEY = 64
"""Longest key [characters]."""
MAX_INT_DIGITS = 19
"""Most digits of an integer (TOML integers are 64-bit)."""
_INT64 = (-(1 << 63), (1 << 63) - 1)


def _shorten(text: str, limit: int = 60) -> str:
    """``text`` cut to ``limit`` characters, the cut marked by the number left out."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}...({len(text) - limit} more characters)"


def check_limits(data: Any) -> None:
    """Refuse, before any schema sees it, a mapping nested deeper than MAX_DEPTH, an array
    longer than MAX_ARRAY, a string longer than MAX_STRING, a key longer than MAX_KEY or an
    integer outside the 64-bit range of TOML; the message names the key path.

    Iterative (no recursion), so any depth the parser accepted is walked safely."""
    stack: list[tuple[str, Any, int]] = [("", data, 0)]
    while stack:
        where, node, depth = stack.pop()
        name = where or "scenario"
        if depth > MAX_DEPTH:
            raise ScenarioError(f"{name}: nested {depth} levels deep; allowed: at most "
                                f"{MAX_DEPTH} levels of tables and arrays")
        if isinstance(node, dict):
            for key, value in node.items():
                if len(key) > MAX_KEY:
                    raise ScenarioError(f"{_join(where, [_shorten(key, 40)])}: key of "
                                        f"{len(key)} characters; allowed: keys of at most "
                                        f"{MAX_KEY} characters")
                stack.append((_join(where, [key]), value, depth + 1))
        elif isinstance(node, list):
            if len(node) > MAX_ARRAY:
                raise ScenarioError(f"{name}: an array of {len(node)} entries; allowed: at "
                                    f"most {MAX_ARRAY} entries")
            stack.extend((f"{where}[{i}]", v, depth + 1) for i, v in enumerate(node))
        elif isinstance(node, str) and len(node) > MAX_STRING:
            raise ScenarioError(f"{name}: a string of {len(node)} characters; allowed: at "
                                f"most {MAX_STRING} characters")
        elif isinstance(node, int) and not isinstance(node, bool) and not (
                _INT64[0] <= node <= _INT64[1]):
            raise ScenarioError(f"{name}: an integer outside the 64-bit range; allowed: "
                                f"integers from {_INT64[0]} to {_INT64[1]}")


def scenario_from_dict(data: dict[str, Any], *,
                       base_dir: str | Path | None = None) -> ScenarioHeader:
    """Validate a plain mapping (as parsed from TOML) with the schema of the plant kit that
    its ``plant.model`` names (``magbearing.registry.DEFAULT_MODEL`` when it names none).
    ``base_dir`` (validation context ``"base_dir"``): where relative paths start."""
    from magbearing.interfaces import KitError
    from magbearing.registry import DEFAULT_MODEL, kit_for

    if not isinstance(data, dict):
        raise ScenarioError(f"scenario: {_show(data)} is not a table; allowed: a TOML table")
    check_limits(data)
    plant = data.get("plant", {})
    if not isinstance(plant, dict):
        raise ScenarioError(f"plant: {_show(plant)} is not a table; allowed: a table with "
                            "model = the name of an installed plant kit")
    model = plant.get("model", DEFAULT_MODEL)
    try:
        schema = kit_for(model).scenario_type if isinstance(model, str) else None
    except KitError as exc:
        raise ScenarioError(str(exc)) from None
    if schema is None:
        raise ScenarioError(f"plant.model: {_show(model)} is not a string; allowed: the name "
                            "of an installed plant kit")
    try:
        return schema.model_validate(
            data, context={"base_dir": Path(base_dir) if base_dir is not None else None})
    except ValidationError as exc:
        raise ScenarioError(validation_error_message(exc, schema)) from None


# ----------------------------------------------------------------------------- errors
def _show(value: Any, limit: int = 80) -> str:
    """A short one-line repr of an offending value."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _strip(ann: Any) -> Any:
    """Remove ``Annotated`` wrappers."""
    while typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    return ann


def _is_union(ann: Any) -> bool:
    return typing.get_origin(ann) in (Union, types.UnionType)


def _union_variant(ann: Any, tag: Any) -> Any:
    """The model of a discriminated union whose Literal tag field equals ``tag``."""
    for variant in map(_strip, typing.get_args(ann)):
        if isinstance(variant, type) and issubclass(variant, BaseModel):
            for f in variant.model_fields.values():
                ann_f = f.annotation
                if typing.get_origin(ann_f) is Literal and tag in typing.get_args(ann_f):
                    return variant
    return None


def _variants(ann: Any) -> list[Any]:
    """The models of a (possibly one-member, hence collapsed) discriminated union."""
    ann = _strip(ann)
    return [_strip(v) for v in typing.get_args(ann)] if _is_union(ann) else [ann]


def _union_tag_key(ann: Any) -> str:
    """Name of the Literal field shared by every variant of a discriminated union."""
    variants = _variants(ann)
    names = [n for n, f in variants[0].model_fields.items()
             if typing.get_origin(f.annotation) is Literal]
    for name in names:
        if all(name in v.model_fields for v in variants):
            return name
    return "type"


def _resolve(loc: tuple, root: type[BaseModel]) -> tuple[list[str], FieldInfo | None, Any]:
    """Walk a pydantic error ``loc`` along the schema.

    Returns the path parts (keys and ``[i]`` indices, union tags dropped), the
    innermost field reached and the annotation at the end of the walk.
    """
    parts: list[str] = []
    field: FieldInfo | None = None
    ann: Any = root
    for item in loc:
        ann = _strip(ann)
        if _is_union(ann):
            variant = _union_variant(ann, item)
            if variant is not None:
                ann = variant
                continue
            members = [a for a in typing.get_args(ann) if a is not type(None)]
            if len(members) == 1:            # an optional section: ``Model | None``
                ann = _strip(members[0])
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            if item not in ann.model_fields and _union_variant(typing.Union[ann, None],
                                                               item) is ann:
                continue        # the tag of a one-member discriminated union (collapsed)
            parts.append(str(item))
            field = ann.model_fields.get(str(item))
            ann = field.annotation if field is not None else None
            continue
        origin, args = typing.get_origin(ann), typing.get_args(ann)
        if origin in (tuple, list) and isinstance(item, int):
            parts.append(f"[{item}]")
            if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
                ann = args[0]
            elif origin is tuple:
                ann = args[item] if item < len(args) else None
            else:
                ann = args[0] if args else None
        elif origin is dict:
            parts.append(str(item))
            ann = args[1] if len(args) == 2 else None
        else:
            parts.append(f"[{item}]" if isinstance(item, int) else str(item))
            ann = None
    return parts, field, ann


def _join(prefix: str, parts: list[str]) -> str:
    out = prefix
    for part in parts:
        if part.startswith("["):
            out += part
        elif part:
            out = f"{out}.{part}" if out else part
    return out


def _allowed(field: FieldInfo | None) -> str:
    """Human-readable allowed values of a field: kind, range and unit."""
    if field is None:
        return "see the scenario schema"
    extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
    if "allowed" in extra:
        return str(extra["allowed"])
    ann = _strip(field.annotation)
    if typing.get_origin(ann) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(ann))
    finite = any(getattr(m, "allow_inf_nan", None) is False for m in field.metadata)
    kind = {float: "a finite number" if finite else "a number", int: "an integer",
            bool: "true or false", str: "a string"}.get(ann, field.description or "see the schema")
    bounds = []
    for m in field.metadata:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="),
                          ("min_length", "of length >=")):
            if getattr(m, attr, None) is not None:
                bounds.append(f"{sym} {getattr(m, attr):g}")
    if ann is str and bounds:
        kind, bounds = "a non-empty string", []
    unit = extra.get("unit")
    text = kind + (" " + " and ".join(bounds) if bounds else "")
    if ann is float and field.default is not None and field.default == math.inf:
        text += ", or inf"
    return text + (f" [{unit}]" if unit and ann in (float, int) else "")


_TYPE_NAMES = {"float_type": "a number", "int_type": "an integer", "bool_type": "a boolean",
               "string_type": "a string", "model_type": "a table", "dict_type": "a table",
               "model_attributes_type": "a table", "tuple_type": "an array",
               "list_type": "an array", "int_from_float": "an integer",
               "float_parsing": "a number", "int_parsing": "an integer"}
_RANGE_ERRORS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal",
                 "finite_number", "string_too_short", "string_too_long"}


def validation_error_message(exc: ValidationError, root: type[BaseModel], prefix: str = "") -> str:
    """Turn the first error of a pydantic ``ValidationError`` into one line.

    ``root`` is the model that was validated and ``prefix`` its dotted path in
    a scenario file (``""`` for :class:`Scenario`).
    """
    errors = exc.errors(include_url=False)
    # A misspelt key shows up as "missing" plus "unknown key": report the unknown key.
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    kind, loc, value = err["type"], tuple(err["loc"]), err.get("input")
    ctx = err.get("ctx") or {}
    parts, field, ann = _resolve(loc, root)
    if kind == "extra_forbidden":
        parent_parts, parent_field, parent_ann = _resolve(loc[:-1], root)
        known = sorted({n for v in _variants(parent_ann)
                        if isinstance(v, type) and issubclass(v, BaseModel)
                        for n in v.model_fields})
        where = _join(prefix, parent_parts)
        return unknown_key_message(f"{where}." if where else "", str(loc[-1]), known)
    path = _join(prefix, parts) or "scenario"
    if kind == "value_error":
        cause = ctx.get("error")
        if isinstance(cause, ParameterError):
            return " ".join(str(cause).split())
        if isinstance(cause, ScenarioProblem):
            full = _join(path if parts or prefix else "", [cause.field]) or path
            return f"{full}: {_show(cause.value)} {cause.reason}; allowed: {cause.allowed}"
        return f"{path}: {_show(value)} is invalid: {' '.join(str(cause).split())}"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        key = _union_tag_key(ann)
        tags = sorted(t for v in _variants(ann) for f in [v.model_fields.get(key)]
                      if f is not None for t in typing.get_args(f.annotation))
        choices = "one of " + ", ".join(repr(t) for t in tags)
        if kind == "union_tag_not_found":
            if not isinstance(value, dict):
                return (f"{path}: {_show(value)} is not a table; "
                        f"allowed: a table with {key} = {choices}")
            return f"{path}.{key}: missing; allowed: {choices}"
        return f"{path}.{key}: {_show(ctx.get('tag'))} is not a known {key}; allowed: {choices}"
    if kind == "missing":
        return f"{path}: missing; required: {_allowed(field)}"
    if kind in _TYPE_NAMES:
        return f"{path}: {_show(value)} is not {_TYPE_NAMES[kind]}; allowed: {_allowed(field)}"
    if kind in _RANGE_ERRORS:
        return f"{path}: {_show(value)} is out of range; allowed: {_allowed(field)}"
    if kind == "literal_error":
        return f"{path}: {_show(value)} is not allowed; allowed: {_allowed(field)}"
    if kind in ("too_short", "too_long"):
        n = ctx.get("actual_length")
        return f"{path}: {_show(value)} has {n} entries; allowed: {_allowed(field)}"
    return f"{path}: {_show(value)} is invalid: {' '.join(str(err['msg']).split())}"


# ----------------------------------------------------------------------------- dumping
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def _key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _string(key)


def _string(text: str) -> str:
    """A TOML basic string."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(value: Any) -> str:
    """A TOML inline value (scalars and arrays of them)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".eE") else text + ".0"
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _unit_comment(model: BaseModel, name: str) -> str:
    info = type(model).model_fields[name]
    extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
    return f"  # {extra['unit']}" if extra.get("unit") and extra["unit"] != "1" else ""


def _is_model_array(value: Any) -> bool:
    return isinstance(value, tuple) and bool(value) and all(isinstance(v, BaseModel) for v in value)


def _emit(model: BaseModel, header: str, lines: list[str]) -> None:
    """Append ``model`` as TOML: its values first, then its sub-tables."""
    names = list(type(model).model_fields)
    tables = [n for n in names if isinstance(getattr(model, n), (BaseModel, dict))
              or _is_model_array(getattr(model, n))]
    for name in names:
        if name not in tables and getattr(model, name) is not None:   # None: the default
            lines.append(f"{_key(name)} = {_value(getattr(model, name))}"
                         + _unit_comment(model, name))
    for name in tables:
        value = getattr(model, name)
        full = f"{header}.{_key(name)}" if header else _key(name)
        if isinstance(value, BaseModel):
            if any(not isinstance(getattr(value, n), BaseModel) for n in type(value).model_fields):
                lines.extend(["", f"[{full}]"])
            _emit(value, full, lines)
        elif isinstance(value, dict):
            if not value:
                continue
            lines.extend(["", f"[{full}]"])
            lines.extend(f"{_key(k)} = {_value(v)}" for k, v in value.items())
        else:
            for item in value:
                lines.extend(["", f"[[{full}]]"])
                _emit(item, full, lines)


def dump_scenario(sc: ScenarioHeader) -> str:
    """Write a scenario as TOML text; ``load_scenario_text(dump_scenario(sc)) == sc``."""
    lines: list[str] = []
    _emit(sc, "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"
