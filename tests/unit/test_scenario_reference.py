"""The scenario reference generated from the schema, the JSON Schema, ``magbearing schema``."""

import json
import tomllib
from importlib import resources

import pytest

from magbearing.cli import main
from magbearing.kit import kits
from magbearing.scenario.reference import NO_VALUE, json_schema, reference_markdown

MODELS = ("bsm", "ems_wheel")
SHIPPED = {"bsm": ("demo.toml", "bsm_fig6.toml", "bsm_fig7.toml", "bsm_lvad.toml"),
           "ems_wheel": ("ems_levitation.toml", "ems_paper_gains.toml")}


def _shipped(name):
    return tomllib.loads((resources.files("magbearing") / "scenarios" / name).read_text())


def _resolve(schema, node):
    while "$ref" in node:
        node = schema["$defs"][node["$ref"].split("/")[-1]]
    return node


def _schema_keys(schema, node=None, prefix=""):
    """(dotted path, unit or None) of every key in the JSON Schema, walked independently
    of the Markdown generator: sub-tables, arrays of tables, unions and optional values."""
    node = _resolve(schema, schema if node is None else node)
    for name, prop in node.get("properties", {}).items():
        path = f"{prefix}{name}"
        yield path, prop.get("unit")
        for sub in [prop, *prop.get("oneOf", []), *prop.get("anyOf", [])]:
            sub = _resolve(schema, sub)
            if sub.get("type") == "array" and isinstance(sub.get("items"), dict):
                sub = _resolve(schema, sub["items"])
            if "properties" in sub:
                yield from _schema_keys(schema, sub, f"{path}.")


def _rows(markdown):
    """dotted path -> list of the table rows (cells) listing it."""
    rows = {}
    for line in markdown.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            rows.setdefault(cells[0].strip("`"), []).append(cells)
    return rows


@pytest.mark.parametrize("model", MODELS)
def test_every_field_of_the_schema_is_in_the_reference_with_its_unit(model):
    text = reference_markdown(model, f"Reference of {model}")
    assert text.startswith(f"# Reference of {model}\n")
    rows = _rows(text)
    keys = list(_schema_keys(json_schema(model)))
    assert len(keys) > 30
    for path, unit in keys:
        assert path in rows, f"{path} missing from the reference"
        for cells in rows[path]:
            assert len(cells) == 6, cells
            assert cells[2] == (unit.replace("|", "\\|") if unit else NO_VALUE), (path, cells)
            assert cells[5] != NO_VALUE or path.endswith("overrides"), (path, cells)


def test_slice_motor_reference_lists_ranges_defaults_and_variants():
    rows = _rows(reference_markdown("bsm", "bsm"))
    _, typ, unit, allowed, default, text = rows["controller.sample_time"][0]
    assert (typ, unit, allowed, default) == ("number", "s", ">= 1e-06 and &lt;= 0.01", "`0.0001`")
    assert "sample time" in text
    assert rows["controller.state_poles"][0][2] == "rad/s"
    assert "exactly 3 [re, im] pairs" in rows["controller.state_poles"][0][3]
    assert rows["controller.observer_zeta"][0][2:4] == ["1", "> 0.0 and &lt; 1.0"]
    assert rows["controller.type"][0][3].startswith('one of "baseline", "internal_model"')
    assert rows["plant.overrides"][0][1] == "table (name -> value)"
    assert rows["window.settle_time"][0][1:3] == ["number (optional)", "s"]
    assert rows["window.settle_time"][0][4] == "not set"
    assert rows["disturbance.t_off"][0][4] == "`inf`"
    assert rows["t_end"][0][4] == "required"
    # the speed profile: one table per variant, each with its discriminating key
    assert [c[3] for c in rows["speed.profile"]] == ['"constant"', '"ramp"', '"heartbeat"']
    assert "speed.mean_rpm" in rows and "speed.ramp_end" in rows
    text = reference_markdown("bsm", "bsm")
    for heading in ('## `[speed]` with `profile = "ramp"`', "## `[plant]` with `model = \"bsm\"`",
                    "## `[[window]]` (array of tables)", "## `[sensors.position]`"):
        assert heading in text


def test_ems_reference_lists_nested_and_optional_tables():
    rows = _rows(reference_markdown("ems_wheel", "ems"))
    assert rows["controller.sample_time"][0][2] == "s"
    assert rows["controller.tuning"][0][1] == "table (optional)"
    assert rows["controller.tuning.phase_margin_deg"][0][2:4] == ["deg", "> 0.0 and &lt; 90.0"]
    assert rows["controller.kp"][0][2] == "N/m, N m/rad, N m/rad"
    assert rows["push"][0][3] == "at most 8 entries"
    assert rows["push.peak"][0][2] == "N"
    assert rows["plant.overrides"][0][4] == "`{}`"
    assert rows["sensors.gap.adc_bits"][0][2:5] == ["bit", "0 (ideal) or an integer 2..24 [bit]",
                                                    "`12`"]


@pytest.mark.parametrize("model", MODELS)
def test_json_schema_names_the_kit_and_is_strict_json(model):
    schema = json_schema(model)
    assert schema["$id"] == f"urn:magbearing:scenario:{model}"
    assert kits()[model].title in schema["title"] and model in schema["title"]
    assert schema["$schema"].endswith("2020-12/schema")
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) >= {"name", "t_end"}
    json.loads(json.dumps(schema, allow_nan=False))


def _check(schema, node, value, where=""):
    """A small JSON Schema check (types, required and unknown keys, enums, bounds, items,
    oneOf / anyOf) for when the jsonschema package is not installed."""
    node = _resolve(schema, node)
    if "oneOf" in node or "anyOf" in node:
        ok = 0
        for sub in node.get("oneOf", node.get("anyOf")):
            try:
                _check(schema, sub, value, where)
                ok += 1
            except AssertionError:
                pass
        assert ok == 1 if "oneOf" in node else ok >= 1, f"{where}: no variant fits {value!r}"
        return
    kinds = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None),
             "integer": int, "number": (int, float)}
    if "type" in node:
        assert isinstance(value, kinds[node["type"]]), f"{where}: {value!r} not {node['type']}"
        if node["type"] in ("integer", "number"):
            assert not isinstance(value, bool), where
    if "const" in node:
        assert value == node["const"], where
    if "enum" in node:
        assert value in node["enum"], where
    for key, test in (("minimum", float.__ge__), ("exclusiveMinimum", float.__gt__),
                      ("maximum", float.__le__), ("exclusiveMaximum", float.__lt__)):
        if key in node:
            assert test(float(value), float(node[key])), f"{where}: {value} {key}"
    if isinstance(value, dict):
        for key in node.get("required", []):
            assert key in value, f"{where}.{key}: required"
        props = node.get("properties", {})
        if node.get("additionalProperties") is False:
            assert set(value) <= set(props), f"{where}: unknown {set(value) - set(props)}"
        for key, item in value.items():
            if key in props:
                _check(schema, props[key], item, f"{where}.{key}")
    if isinstance(value, list):
        for j, item in enumerate(value):
            prefix = node.get("prefixItems", [])
            sub = prefix[j] if j < len(prefix) else node.get("items")
            if sub is not None:
                _check(schema, sub, item, f"{where}[{j}]")


def _validate(schema, data):
    try:
        import jsonschema
    except ImportError:
        _check(schema, schema, data)
    else:
        jsonschema.Draft202012Validator(schema).validate(data)


def _invalid(schema, data):
    try:
        import jsonschema
    except ImportError:
        with pytest.raises(AssertionError):
            _check(schema, schema, data)
    else:
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.Draft202012Validator(schema).validate(data)


@pytest.mark.parametrize("model", MODELS)
def test_json_schema_validates_the_shipped_scenarios_and_refuses_bad_ones(model):
    schema = json_schema(model)
    for name in SHIPPED[model]:
        data = _shipped(name)
        _validate(schema, data)
        _check(schema, schema, data)              # also the structural check, always
    data = _shipped(SHIPPED[model][0])
    _invalid(schema, {**data, "controller": {**data.get("controller", {}), "sample_tme": 1e-4}})
    _invalid(schema, {**data, "t_end": "0.1"})
    _invalid(schema, {k: v for k, v in data.items() if k != "name"})


def test_cli_schema_prints_one_kit(capsys):
    assert main(["schema", "--model", "bsm"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == json_schema("bsm")


def test_cli_schema_writes_a_file_and_a_folder(tmp_path, capsys):
    target = tmp_path / "ems.json"
    assert main(["schema", "--model", "ems_wheel", "--out", str(target)]) == 0
    assert json.loads(target.read_text())["$id"] == "urn:magbearing:scenario:ems_wheel"
    folder = tmp_path / "all"
    assert main(["schema", "--out", str(folder)]) == 0
    written = sorted(p.name for p in folder.iterdir())
    assert written == sorted(f"scenario-{m}.schema.json" for m in kits())
    capsys.readouterr()


def test_cli_schema_unknown_model_is_bad_input(capsys):
    assert main(["schema", "--model", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: plant.model: 'nope'") and len(err.splitlines()) == 1
