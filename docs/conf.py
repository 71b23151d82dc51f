"""Sphinx configuration of the magbearing documentation.

Build: ``sphinx-build -W -b html docs docs/_build/html`` (``pip install -e ".[docs]"``).
The pages are Markdown (MyST); the API reference comes from the numpydoc docstrings
(autodoc + napoleon); the scenario reference of every installed plant kit is generated
from its schema (``magbearing.scenario.reference``) into ``_generated/`` on each build.
"""

from __future__ import annotations

from pathlib import Path

from magbearing import __version__
from magbearing.kit import kits
from magbearing.scenario.reference import reference_markdown

project = "magbearing"
author = "magbearing contributors"
copyright = "magbearing contributors, MIT license"
release = version = __version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "notebooks", "**/.ipynb_checkpoints"]
html_theme = "alabaster"

# numpydoc docstrings (Parameters / Returns / Raises sections)
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = True            # "Attributes" of a dataclass: no second description
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False}

# anchors for headings down to level 3, so that links such as `results.md#time-series`
# resolve as they do on GitHub
myst_heading_anchors = 3


def _write_scenario_references(app) -> None:
    """docs/_generated/scenario-<model>.md for every installed kit, from its schema."""
    out = Path(app.srcdir) / "_generated"
    out.mkdir(exist_ok=True)
    wanted = {}
    for model, kit in sorted(kits().items()):
        wanted[f"scenario-{model}.md"] = reference_markdown(
            model, f"Scenario reference: {kit.title} (`{model}`)")
    for old in out.glob("scenario-*.md"):
        if old.name not in wanted:
            old.unlink()
    for name, text in wanted.items():
        path = out / name
        if not path.exists() or path.read_text() != text:   # unchanged files stay unchanged
            path.write_text(text)


def setup(app) -> None:
    app.connect("builder-inited", _write_scenario_references)
