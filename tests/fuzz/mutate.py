"""A deterministic mutator of scenario files: each mutant is a base scenario with one
defect of one class, as a tester would try them.

Classes (``CLASSES``, with the number of mutants per base scenario): deleted keys,
misspelt keys, mistyped values, special numbers, out-of-range values (schema ranges and
physically absurd plant parameters), structure (tables for values, values for tables,
arrays of tables, too many disturbances), huge arrays, deep nesting, duplicate keys,
invalid syntax, unicode, empty files, binary files, long strings and numbers.

``mutants()`` yields :class:`Mutant` objects (name, class, base, bytes), the same ones on
every call: every random choice comes from a generator seeded by (base, class, index).
"""

from __future__ import annotations

import copy
import dataclasses
import gzip
import math
import random
import re
import tomllib
from dataclasses import dataclass
from typing import Any, Callable, Iterator

from bases import BASES

CLASSES: dict[str, int] = {
    "deleted_key": 60, "misspelt_key": 50, "mistyped_value": 60, "special_number": 80,
    "out_of_range": 80, "structure": 50, "huge_array": 20, "deep_nesting": 20,
    "duplicate_key": 30, "invalid_syntax": 50, "unicode": 40, "empty": 10, "binary": 10,
    "long_string": 20,
}
"""Mutants per base scenario and class: 580 per base, 1740 over the three bases."""

TOTAL = len(BASES) * sum(CLASSES.values())


@dataclass(frozen=True)
class Mutant:
    name: str              # "<base>-<class>-<index>"
    kind: str              # the class
    base: str
    data: bytes
    what: str              # the mutation, one line


# ----------------------------------------------------------------------------- TOML text
def _key(k: str) -> str:
    from magbearing.scenario.load import _key as key

    return key(k)


def _inline(v: Any) -> str:
    """A TOML inline value: the scenario writer's, plus raw text (``_Raw``) at any depth."""
    from magbearing.scenario.load import _value

    if isinstance(v, _Raw):
        return v.text
    if isinstance(v, list):
        return "[" + ", ".join(_inline(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_inline(x)}" for k, x in v.items()) + "}"
    return _value(v)


@dataclass(frozen=True)
class _Raw:
    """A value written as it is (a TOML datetime, for example)."""

    text: str


def dump(data: dict) -> str:
    """Top-level values, then one ``[table]`` per top-level table with inline values."""
    lines = [f"{_key(k)} = {_inline(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{_key(k)}]")
            lines.extend(f"{_key(a)} = {_inline(b)}" for a, b in v.items())
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- helpers
def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path (tuple of keys and list indices) below ``node``."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(prefix + (k,))
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            if isinstance(v, (dict, list)):
                out.extend(_paths(v, prefix + (i,)))
    return out


def _get(data, path):
    for p in path:
        data = data[p]
    return data


def _parent(data, path):
    return _get(data, path[:-1]), path[-1]


def _leaves(data, kinds=(int, float, str, bool, list)) -> list[tuple]:
    return [p for p in _paths(data) if isinstance(_get(data, p), kinds)
            and not (isinstance(_get(data, p), list) and _get(data, p)
                     and isinstance(_get(data, p)[0], dict))]


def _numbers(data) -> list[tuple]:
    return [p for p in _leaves(data, (int, float)) if not isinstance(_get(data, p), bool)]


def _show(path) -> str:
    return ".".join(str(p) for p in path)


def _plant_fields(text: str) -> dict[str, float]:
    """The plant parameters of a base scenario (name -> value), for absurd overrides."""
    from magbearing.scenario import load_scenario_text

    params = load_scenario_text(text).plant.params()
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)
            if isinstance(getattr(params, f.name), (int, float))}


# ----------------------------------------------------------------------------- classes
def deleted_key(rng, data, text, base):
    path = rng.choice(_paths(data))
    node, k = _parent(data, path)
    del node[k]
    return dump(data), f"deleted {_show(path)}"


def _misspell(rng, key: str) -> str:
    ops = ["swap", "drop", "add", "case", "dash", "space", "plural"]
    for _ in range(10):
        op = rng.choice(ops)
        if op == "swap" and len(key) > 1:
            i = rng.randrange(len(key) - 1)
            new = key[:i] + key[i + 1] + key[i] + key[i + 2:]
        elif op == "drop" and len(key) > 1:
            i = rng.randrange(len(key))
            new = key[:i] + key[i + 1:]
        elif op == "add":
            i = rng.randrange(len(key) + 1)
            new = key[:i] + rng.choice("aeiostx_") + key[i:]
        elif op == "case":
            new = key.upper() if key != key.upper() else key.lower() + "X"
        elif op == "dash":
            new = key.replace("_", "-") if "_" in key else key + "-1"
        elif op == "space":
            new = key.replace("_", " ") if "_" in key else " " + key
        else:
            new = key + "s"
        if new != key:
            return new
    return key + "_x"


def misspelt_key(rng, data, text, base):
    path = rng.choice([p for p in _paths(data) if isinstance(p[-1], str)])
    node, k = _parent(data, path)
    new = _misspell(rng, k)
    node[new] = node.pop(k)
    return dump(data), f"renamed {_show(path)} to {new!r}"


WRONG_TYPES: list[Any] = ["abc", "1e-4", "", True, False, 7, 0.5, [1, 2], [], {"a": 1}, {},
                          _Raw("1979-05-27T07:32:00Z"), _Raw("07:32:00"), _Raw("1979-05-27"),
                          [[1.0, 2.0]], ["x", "y"], [True]]


def mistyped_value(rng, data, text, base):
    path = rng.choice(_leaves(data))
    node, k = _parent(data, path)
    old = node[k]
    choices = [v for v in WRONG_TYPES if type(v) is not type(old)]
    node[k] = copy.deepcopy(rng.choice(choices))
    return dump(data), f"{_show(path)} = {_inline(node[k])} (was {type(old).__name__})"


SPECIAL: list[Any] = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, -5e-324, 1e-300,
                      1e308, -1e308, 1.7976931348623157e308, 2 ** 63 - 1, -2 ** 63, 0, -1,
                      1e-12, 1e12, 2.2250738585072014e-308]


def special_number(rng, data, text, base):
    path = rng.choice(_numbers(data) + _leaves(data, (list,)))
    node, k = _parent(data, path)
    value = rng.choice(SPECIAL)
    if isinstance(node[k], list) and node[k]:       # inside an array: one entry
        arr, j = node[k], rng.randrange(len(node[k]))
        if isinstance(arr[j], list) and arr[j]:
            arr[j][rng.randrange(len(arr[j]))] = value
        else:
            arr[j] = value
    else:
        node[k] = value
    return dump(data), f"{_show(path)}: a special number {_inline(value)}"


def out_of_range(rng, data, text, base):
    if rng.random() < 0.4:                            # a physically absurd plant parameter
        fields = _plant_fields(text)
        name = rng.choice(sorted(fields))
        factor = rng.choice([1e-300, 1e-12, 1e-6, 1e6, 1e12, 1e300, -1.0, 0.0])
        value = fields[name] * factor if fields[name] else factor
        if isinstance(fields[name], int) and not isinstance(fields[name], bool):
            value = rng.choice([0, -1, 10 ** 6, 2 ** 40])
        data.setdefault("plant", {}).setdefault("overrides", {})[name] = value
        return dump(data), f"plant.overrides.{name} = {_inline(value)}"
    path = rng.choice(_numbers(data))
    node, k = _parent(data, path)
    old = node[k]
    if isinstance(old, int):
        value = rng.choice([old + 1, old - 1, -old - 1, old * 1000 + 1, 10 ** 9, -(10 ** 9)])
    else:
        value = rng.choice([-old if old else -1.0, old * 1e3 + 1e-3, old * 1e6 + 1.0,
                            old * 1e-6, 1e9, -1e9, old + 3600.0])
    node[k] = value
    return dump(data), f"{_show(path)} = {_inline(value)} (was {_inline(old)})"


def structure(rng, data, text, base):
    op = rng.choice(["table_to_value", "value_to_table", "table_to_array", "array_to_table",
                     "move_key", "unknown_table", "many_entries", "root_array"])
    tables = [p for p in _paths(data) if isinstance(_get(data, p), dict)]
    arrays = [p for p in _paths(data) if isinstance(_get(data, p), list) and _get(data, p)
              and isinstance(_get(data, p)[0], dict)]
    if op == "table_to_value" and tables:
        path = rng.choice(tables)
        node, k = _parent(data, path)
        node[k] = rng.choice([1, "x", 0.5, True, []])
    elif op == "value_to_table":
        path = rng.choice(_leaves(data))
        node, k = _parent(data, path)
        node[k] = {"value": node[k]}
    elif op == "table_to_array" and tables:
        path = rng.choice(tables)
        node, k = _parent(data, path)
        node[k] = [node[k], copy.deepcopy(node[k])]
    elif op == "array_to_table" and arrays:
        path = rng.choice(arrays)
        node, k = _parent(data, path)
        node[k] = node[k][0]
    elif op == "move_key":
        path = rng.choice(_leaves(data))
        node, k = _parent(data, path)
        value = node.pop(k) if isinstance(node, dict) else None
        dest = rng.choice([data] + [_get(data, p) for p in tables])
        dest[str(k)] = value if value is not None else 1
    elif op == "unknown_table":
        data[rng.choice(["extra", "controler", "Plant", "sensor"])] = {"a": 1}
    elif op == "many_entries":
        key = "push" if "push" in data else "disturbance"
        entry = (data.get(key) or [{}])[0]
        n = rng.choice([9, 17, 33, 100, 1000])
        data[key] = [copy.deepcopy(entry) for _ in range(n)]
        return dump(data), f"{key}: {n} entries"
    else:
        return "[[scenario]]\n" + text, "the whole scenario as an array of tables"
    return dump(data), f"structure: {op}"


def huge_array(rng, data, text, base):
    n = rng.choice([5000, 100_000, 1_000_000])
    op = rng.choice(["leaf", "harmonics", "poles", "disturbances"])
    if op == "leaf":
        path = rng.choice(_leaves(data))
        node, k = _parent(data, path)
        node[k] = [1.0] * n
        return dump(data), f"{_show(path)} = an array of {n} numbers"
    if op == "harmonics":
        data.setdefault("controller", {})["harmonics"] = list(range(1, n + 1))
        return dump(data), f"controller.harmonics = {n} entries"
    if op == "poles":
        data.setdefault("controller", {})["state_poles"] = [[-1000.0, 0.0]] * n
        return dump(data), f"controller.state_poles = {n} pairs"
    entry = "[[disturbance]]\nharmonic = 1\namplitude = 0.01\n"
    return text + entry * min(n, 20_000), f"{min(n, 20_000)} [[disturbance]] tables"


def deep_nesting(rng, data, text, base):
    depth = rng.choice([20, 100, 1000, 5000, 100_000])
    op = rng.choice(["array", "inline_table", "header", "value"])
    if op == "array":
        return (f"deep = {'[' * depth}1{']' * depth}\n" + text,
                f"an array nested {depth} deep")
    if op == "inline_table":
        return ("deep = " + "{a = " * depth + "1" + "}" * depth + "\n" + text,
                f"inline tables nested {depth} deep")
    if op == "header":
        d = min(depth, 2000)
        return text + "\n[" + ".".join(["a"] * d) + "]\nx = 1\n", f"a table header {d} deep"
    path = rng.choice(_leaves(data))
    node, k = _parent(data, path)
    value: Any = node[k]
    for _ in range(min(depth, 200)):
        value = [value]
    node[k] = value
    return dump(data), f"{_show(path)} wrapped in {min(depth, 200)} arrays"


def duplicate_key(rng, data, text, base):
    lines = text.splitlines()
    op = rng.choice(["key", "key", "header", "table_and_value"])
    if op == "key":
        idx = [i for i, ln in enumerate(lines) if re.match(r"^[A-Za-z_]+\s*=", ln)]
        i = rng.choice(idx)
        lines.insert(i + 1, lines[i])
        return "\n".join(lines) + "\n", f"line {i + 1} twice: {lines[i].split('=')[0].strip()}"
    if op == "header":
        idx = [i for i, ln in enumerate(lines) if re.match(r"^\[[A-Za-z_.]+\]", ln)]
        i = rng.choice(idx)
        return text + "\n" + lines[i] + "\n", f"table header {lines[i]} twice"
    table = rng.choice([k for k, v in data.items() if isinstance(v, dict)])
    return f"{table} = 1\n" + text, f"{table} as a value and a table"


def invalid_syntax(rng, data, text, base):
    op = rng.choice(["truncate", "delete_char", "insert_char", "unterminated", "colon",
                     "join_lines", "bad_escape", "bare_word"])
    if op == "truncate":
        cut = rng.randrange(1, len(text))
        return text[:cut], f"truncated at character {cut}"
    if op == "delete_char":
        specials = [i for i, c in enumerate(text) if c in '[]="{}.,']
        i = rng.choice(specials)
        return text[:i] + text[i + 1:], f"deleted {text[i]!r} at {i}"
    if op == "insert_char":
        i = rng.randrange(len(text))
        c = rng.choice('[]={}"#\\,.\'')
        return text[:i] + c + text[i:], f"inserted {c!r} at {i}"
    if op == "unterminated":
        return text.replace('"', "", 1), "an unterminated string"
    if op == "colon":
        return text.replace(" = ", ": ", 1), "':' for '='"
    if op == "join_lines":
        lines = text.splitlines()
        idx = [i for i, ln in enumerate(lines[:-1]) if "=" in ln and "=" in lines[i + 1]]
        i = rng.choice(idx)
        return "\n".join(lines[:i] + [lines[i].split("#")[0] + " " + lines[i + 1]]
                         + lines[i + 2:]), f"lines {i + 1} and {i + 2} joined"
    if op == "bad_escape":
        return 'name = "bad \\q escape"\n' + text, "an invalid escape"
    return "this is not toml\n" + text, "a bare word"


UNICODE = ["\u00e9l\u00e8ve", "\u30e2\u30fc\u30bf\u30fc", "\U0001F9F2\U0001F300",
           "\u202eRTL\u202c", "e\u0301\u0301\u0301", "zero\u200bwidth", "\ufeffbom",
           "\u0000nul", "\U0010FFFF", "\u00a0nbsp", "\uff11\uff45\uff0d\uff14"]


def unicode(rng, data, text, base):
    op = rng.choice(["value", "key", "bom", "nbsp", "fullwidth", "name_long", "surrogate"])
    if op == "value":
        path = rng.choice(_leaves(data))
        node, k = _parent(data, path)
        node[k] = rng.choice(UNICODE)
        return dump(data), f"{_show(path)} = a unicode string"
    if op == "key":
        path = rng.choice([p for p in _paths(data) if isinstance(p[-1], str)])
        node, k = _parent(data, path)
        new = k + rng.choice(UNICODE)
        node[new] = node.pop(k)
        return dump(data), f"{_show(path)} renamed with unicode"
    if op == "bom":
        return "\ufeff" + text, "a byte-order mark"
    if op == "nbsp":
        return text.replace(" = ", "\u00a0=\u00a0", 3), "no-break spaces around '='"
    if op == "fullwidth":
        return re.sub(r"= (\d)", lambda m: "= " + chr(0xFF10 + int(m.group(1))), text, 3), \
            "full-width digits"
    if op == "name_long":
        data["name"] = "\U0001F9F2" * rng.choice([100, 5000, 200_000])
        return dump(data), "a long unicode name"
    return 'name = "\\uD800"\n' + text, "an escaped lone surrogate"


def empty(rng, data, text, base):
    return rng.choice(["", "\n", "   \n\t\n", "# only a comment\n", "[controller]\n",
                       'name = "x"\n', "\r\n\r\n", "[]\n", "[[]]\n", "=\n"]), "an empty file"


def binary(rng, data, text, base):
    op = rng.choice(["random", "elf", "png", "utf16", "gzip", "latin1"])
    if op == "random":
        return bytes(rng.randrange(256) for _ in range(rng.choice([16, 4096]))), "random bytes"
    if op == "elf":
        return b"\x7fELF\x02\x01\x01" + bytes(rng.randrange(256) for _ in range(512)), "an ELF"
    if op == "png":
        return b"\x89PNG\r\n\x1a\n" + bytes(range(256)), "a PNG header"
    if op == "utf16":
        return text.encode("utf-16"), "UTF-16 text"
    if op == "gzip":
        return gzip.compress(text.encode(), mtime=0), "gzip of the scenario"
    return text.replace("name", "n\u00e4me", 1).encode("latin-1", "replace"), "latin-1 text"


def long_string(rng, data, text, base):
    op = rng.choice(["name", "description", "key", "digits", "float_digits", "set"])
    n = rng.choice([5000, 100_000, 1_000_000])
    if op == "name":
        data["name"] = "n" * n
        return dump(data), f"name of {n} characters"
    if op == "description":
        data["description"] = "d" * n
        return dump(data), f"description of {n} characters"
    if op == "key":
        return "k" * n + " = 1\n" + text, f"a key of {n} characters"
    if op == "digits":
        digits = min(n, 100_000)
        return text.replace("seed = ", f"seed = {'9' * digits}\nxseed = ", 1), \
            f"an integer of {digits} digits"
    if op == "float_digits":
        path = rng.choice(_numbers(data))
        node, k = _parent(data, path)
        node[k] = _Raw("0." + "0" * min(n, 100_000) + "1")
        return dump(data), f"{_show(path)}: a float of {min(n, 100_000)} digits"
    data.setdefault("plant", {})["parameter_set"] = "p" * n
    return dump(data), f"plant.parameter_set of {n} characters"


MUTATORS: dict[str, Callable] = {
    "deleted_key": deleted_key, "misspelt_key": misspelt_key,
    "mistyped_value": mistyped_value, "special_number": special_number,
    "out_of_range": out_of_range, "structure": structure, "huge_array": huge_array,
    "deep_nesting": deep_nesting, "duplicate_key": duplicate_key,
    "invalid_syntax": invalid_syntax, "unicode": unicode, "empty": empty, "binary": binary,
    "long_string": long_string,
}


def make(base: str, kind: str, index: int) -> Mutant:
    """Mutant number ``index`` of class ``kind`` of base scenario ``base``."""
    text = BASES[base]()
    rng = random.Random(f"{base}:{kind}:{index}")
    out, what = MUTATORS[kind](rng, tomllib.loads(text), text, base)
    data = out if isinstance(out, bytes) else out.encode("utf-8", "surrogatepass")
    return Mutant(f"{base}-{kind}-{index:03d}", kind, base, data, what)


def mutants() -> Iterator[Mutant]:
    """All TOTAL mutants, interleaved (base, then class, round-robin by index), so that any
    prefix or regular sample covers every base and every class."""
    order = [(b, k, i) for i in range(max(CLASSES.values()))
             for k, n in CLASSES.items() if i < n for b in BASES]
    for base, kind, i in order:
        yield make(base, kind, i)


def sample(n: int) -> list[tuple[str, str, int]]:
    """(base, class, index) of ``n`` mutants spread over the full set: every class of every
    base first (index 0), then further indices in turn."""
    order = [(b, k, i) for i in range(max(CLASSES.values()))
             for k, m in CLASSES.items() if i < m for b in BASES]
    return order[:n]
