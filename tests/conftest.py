import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, settings

# With CATCHMAP_FRESH_CACHE=1 (CI sets it) compiled code goes to a fresh cache, so the
# tests compile what they check; otherwise the user's cache serves (a faster inner loop).
if os.environ.get("CATCHMAP_FRESH_CACHE") == "1":
    os.environ["CATCHMAP_CACHE"] = tempfile.mkdtemp(prefix="catchmap-test-cache-")

# The fuzz suites (tests/test_fuzz_*.py) take their example counts from the profile: a
# bounded one in the normal test command, `long` (`--hypothesis-profile=long`, or
# CATCHMAP_FUZZ=long) for a search of at least 10,000 examples over all of them.
_FUZZ = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=False)
settings.register_profile("catchmap", max_examples=20, **_FUZZ)
settings.register_profile("long", max_examples=1500, **_FUZZ)
settings.load_profile(os.environ.get("CATCHMAP_FUZZ", "catchmap"))

# catchmap chooses MuJoCo's OpenGL backend on import; it must come before any `import mujoco`.
import catchmap  # noqa: E402, F401

_SLOW = Path(__file__).with_name("slow_tests.txt")


def pytest_collection_modifyitems(config, items):
    """Tiers: a test using the ``browser`` fixture is ``browser`` and ``slow``; one marked
    ``ray`` is ``slow``; one listed in slow_tests.txt (node ids without parameters,
    measured with ``pytest --durations=0``) is ``slow``."""
    import pytest

    listed = {
        line.strip()
        for line in _SLOW.read_text().splitlines()
        if line.strip() and not line.startswith("#")
    }
    for item in items:
        if "browser" in item.fixturenames:
            item.add_marker(pytest.mark.browser)
        base = item.nodeid.split("[", 1)[0]
        if base in listed or "browser" in item.keywords or "ray" in item.keywords:
            item.add_marker(pytest.mark.slow)
