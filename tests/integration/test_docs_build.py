"""The Sphinx documentation builds without a warning, with the API and scenario references."""

import html
import re
import subprocess
import sys
from pathlib import Path

import pytest

import magbearing.api
from magbearing.kit import kits

DOCS = Path(__file__).resolve().parents[2] / "docs"

pytestmark = pytest.mark.needs("sphinx")


def _text(path):
    """The visible text of an HTML page, whitespace collapsed."""
    raw = re.sub(r"<[^>]+>", " ", path.read_text(encoding="utf-8"))
    return " ".join(html.unescape(raw).replace("\u00b6", " ").split())


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("docs")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", "-d", str(out / "doctrees"), str(DOCS), str(out / "html")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out / "html"


def test_api_page_holds_the_docstrings(site):
    text = _text(site / "api.html")
    doc = magbearing.api.simulate.__doc__
    summary = " ".join(doc.strip().split("\n\n")[0].split())
    assert summary in text
    assert "A run that ends early (touchdown, divergence) is returned, not raised" in text
    assert " ".join(magbearing.api.load_scenario.__doc__.strip().splitlines()[0].split()) in text
    assert "Every installed, working kit by its" in text          # magbearing.kit.kits


def test_every_page_and_every_kit_reference_is_built(site):
    for page in ("index", "getting-started", "bsm_model", "ems_wheel", "architecture",
                 "adding-a-machine", "conventions", "results", "analysis", "paper-audit",
                 "scenario-reference", "api"):
        assert (site / f"{page}.html").is_file(), page
    for model in kits():
        text = _text(site / "_generated" / f"scenario-{model}.html")
        assert f'plant.model = "{model}"' in text
    text = _text(site / "_generated" / "scenario-bsm.html")
    assert "controller.sample_time" in text and "window.settle_time" in text
    index = _text(site / "index.html")
    assert "Getting started" in index and "Scenario reference" in index
