"""Strict JSON: non-finite values, numpy types, complex numbers, atomic writes."""

import json
import math

import numpy as np
import pytest

from magbearing.jsonio import dumps, loads_strict, to_jsonable, write_json


def _strict(text: str):
    def reject(token):
        raise ValueError(f"non-standard JSON constant {token}")

    return json.loads(text, parse_constant=reject)


def test_the_strict_parser_rejects_the_python_extensions():
    for token in ("NaN", "Infinity", "-Infinity"):
        with pytest.raises(ValueError, match=token):
            _strict(f'{{"a": {token}}}')
        with pytest.raises(ValueError, match=token):
            loads_strict(f"[{token}]")


def test_non_finite_values_become_null():
    data = {"inf": math.inf, "minus_inf": -math.inf, "nan": math.nan,
            "np_inf": np.float64("inf"), "np_nan32": np.float32("nan"), "finite": 1.5,
            "nested": [{"x": (math.inf, 2.0)}]}
    got = _strict(dumps(data))
    assert got == {"inf": None, "minus_inf": None, "nan": None, "np_inf": None,
                   "np_nan32": None, "finite": 1.5, "nested": [{"x": [None, 2.0]}]}


def test_numpy_types_become_plain_values():
    data = {"i": np.int64(7), "u": np.uint8(255), "b": np.bool_(True), "f": np.float32(0.25),
            "a": np.array([[1.0, np.inf], [np.nan, -2.0]]), "ai": np.arange(3),
            np.int32(4): "numpy key"}
    got = to_jsonable(data)
    assert got == {"i": 7, "u": 255, "b": True, "f": 0.25,
                   "a": [[1.0, None], [None, -2.0]], "ai": [0, 1, 2], 4: "numpy key"}
    assert type(got["i"]) is int and type(got["b"]) is bool and type(got["f"]) is float
    # a float survives the text round trip exactly (repr is the shortest exact form)
    x = 0.1 + 0.2
    assert _strict(dumps({"x": np.float64(x)}))["x"] == x


def test_complex_numbers_become_pairs():
    got = to_jsonable({"c": 1 - 2j, "nc": np.complex128(3 + 0.5j),
                       "arr": np.array([1j, complex(math.inf, 1.0)])})
    assert got == {"c": [1.0, -2.0], "nc": [3.0, 0.5], "arr": [[0.0, 1.0], [None, 1.0]]}


def test_unknown_types_are_refused():
    with pytest.raises(TypeError, match="object"):
        to_jsonable({"x": object()})
    with pytest.raises(ValueError, match="key"):
        to_jsonable({math.nan: 1})


def test_write_json_is_strict_atomic_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("old")
    assert write_json(path, {"margin": math.inf, "poles": np.array([0.5 + 0.1j])}) == path
    text = path.read_text()
    assert text.endswith("}\n")
    assert _strict(text) == {"margin": None, "poles": [[0.5, 0.1]]}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text('{"old": 1}\n')
    with pytest.raises(TypeError):
        write_json(path, {"bad": object()})
    assert path.read_text() == '{"old": 1}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_a_failed_replace_removes_the_temporary_file(tmp_path, monkeypatch):
    import magbearing.jsonio as jsonio

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(jsonio.os, "replace", fail)
    path = tmp_path / "comparison.json"
    with pytest.raises(OSError, match="disk full"):
        write_json(path, [1, 2])
    assert list(tmp_path.iterdir()) == []
