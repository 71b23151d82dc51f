"""Every generated block of measured numbers in docs/ against a fresh run of its script
(scripts/docs_blocks.py): the committed block passes, and an edited committed number (beyond
the block's stated tolerance) or an edited word fails. The fault campaign's blocks are
checked against its committed rows in tests/integration/test_fault_campaign.py, the
flexible rotor's (with ROSS) in tests/plants/flexible_rotor/test_docs_numbers.py, the
scheduled-gain terms' in tests/plants/bsm/test_scheduled_gain_terms.py."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

from docs_blocks import (block_text, check_blocks, differences, load_script,  # noqa: E402
                         split_numbers)

GENERATORS = ("order_tracking_table", "run_numbers")


@pytest.fixture(scope="module", params=GENERATORS)
def generated(request):
    script = load_script(request.param)
    return script.BLOCKS, {b.name: b.make() for b in script.BLOCKS}


def test_the_committed_blocks_are_those_of_a_fresh_run(generated):
    blocks, fresh = generated
    assert check_blocks(blocks, fresh) == [], (
        "a generated block in docs/ is stale: run its script with --write")


def _edit_one_number(text: str, block) -> str:
    """The block with its last number moved by ten times its tolerance plus one."""
    last = list(re.finditer(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.]*[A-Za-z_])",
                            text))[-1]
    value = float(last.group(0))
    moved = value + 10 * (block.abs_tol + block.rel_tol * abs(value)) + 1.0
    return text[:last.start()] + f"{moved:g}" + text[last.end():]


def test_an_edited_committed_number_or_word_fails_the_check(generated):
    blocks, fresh = generated
    for b in blocks:
        committed = block_text(b.page.read_text(encoding="utf-8"), b.name)
        assert split_numbers(committed)[1], b.name
        edited = _edit_one_number(committed, b)
        assert differences(edited, fresh[b.name], abs_tol=b.abs_tol, rel_tol=b.rel_tol), b.name
        worded = committed.replace("|", "| x", 1)
        assert differences(worded, fresh[b.name], abs_tol=b.abs_tol, rel_tol=b.rel_tol), b.name
