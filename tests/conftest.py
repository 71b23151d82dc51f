"""Test-wide setup: the shared helper modules in tests/support are importable by name, and
every hypothesis test is reproducible (derandomized: the same examples on every run and
machine, no example database), so a property test cannot fail CI by chance."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("magbearing", derandomize=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("magbearing")
