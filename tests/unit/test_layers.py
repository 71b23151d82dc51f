"""The house rules of the layout (docs/architecture.md), checked on the source tree.

- No Python or C file outside ``src/magbearing/plants/`` has a machine's name in its file
  name, and no module outside it imports a kit module: the generic layers reach kits only
  through the registry (``magbearing.kit``).
- The registry is the only place that lists kits: ``pyproject.toml``'s entry points (and
  ``kit.DEFAULT_MODEL``, the model of scenario files that name none).
- A kit imports no other kit.
- The allowed imports between the generic layers hold (a layer imports only layers below
  it).
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

from magbearing.kit import ENTRY_POINT_GROUP, kits

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src" / "magbearing"
SHIPPED = ("bsm", "ems_wheel")
# every name a shipped machine goes by in file names
MACHINE_WORDS = ("bsm", "ems", "wheel", "slice", "huettner", "park")

# layer -> the magbearing packages it may import (besides itself and the generic helpers
# params and kit, which every layer may use)
ALLOWED = {
    "sim": {"_core"},
    "_core": set(),
    "synthesis": {"sim"},
    "controllers": {"sim", "codegen", "synthesis"},
    "codegen": {"_core", "sim", "controllers"},
    "analysis": {"sim", "synthesis"},
    "scenario": {"controllers"},
    "report": {"sim", "analysis", "scenario"},
    "params": set(),
}


def _modules(folder: Path):
    for path in sorted(folder.rglob("*.py")):
        yield path, ast.parse(path.read_text(), filename=str(path))


def _imported(tree: ast.AST) -> set[str]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m == "magbearing" or m.startswith("magbearing.")}


def test_no_machine_name_in_a_generic_file_name():
    bad = [p.relative_to(ROOT) for p in SRC.rglob("*") if p.suffix in (".py", ".c", ".h", ".j2")
           and "plants" not in p.relative_to(SRC).parts
           and any(w in p.name.lower() for w in MACHINE_WORDS)]
    assert not bad, f"machine names in generic file names: {bad}"


def test_no_generic_module_imports_a_kit():
    bad = []
    for path, tree in _modules(SRC):
        if "plants" in path.relative_to(SRC).parts:
            continue
        bad += [f"{path.relative_to(ROOT)}: {m}" for m in _imported(tree)
                if m.startswith("magbearing.plants")]
    assert not bad, "generic modules import kits: " + "; ".join(bad)


def test_kits_import_no_other_kit():
    bad = []
    for kit in SHIPPED:
        for path, tree in _modules(SRC / "plants" / kit):
            bad += [f"{path.relative_to(ROOT)}: {m}" for m in _imported(tree)
                    if m.startswith("magbearing.plants.") and
                    not m.startswith(f"magbearing.plants.{kit}")]
    assert not bad, "; ".join(bad)


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layer_imports_only_what_it_may(layer):
    may = ALLOWED[layer] | {layer, "params", "interfaces", "registry"}
    bad = []
    for path, tree in _modules(SRC / layer):
        for m in _imported(tree):
            parts = m.split(".")
            top = parts[1] if len(parts) > 1 else ""
            if top and top not in may:
                bad.append(f"{path.relative_to(ROOT)}: {m}")
    assert not bad, f"{layer} reaches past its layer: " + "; ".join(bad)


def test_machine_names_as_strings_appear_only_in_the_registry():
    """No string literal naming a shipped plant model outside the kits, except the
    registry's default for scenario files that name no model."""
    bad = []
    for path, tree in _modules(SRC):
        rel = path.relative_to(SRC)
        if "plants" in rel.parts:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value in SHIPPED:
                if rel == Path("registry.py") and node.value == "bsm":
                    continue                    # DEFAULT_MODEL
                bad.append(f"{rel}:{node.lineno}: {node.value!r}")
    assert not bad, "plant names dispatched on outside the registry: " + "; ".join(bad)


def test_the_shipped_kits_register_as_entry_points():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    eps = project["entry-points"][ENTRY_POINT_GROUP]
    assert {k: eps[k] for k in SHIPPED} == {k: f"magbearing.plants.{k}.kit:KIT" for k in SHIPPED}
    assert set(SHIPPED) <= set(kits())
