"""Test-wide setup: the shared helper modules in tests/support are importable by name."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))
