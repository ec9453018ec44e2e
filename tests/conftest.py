import os
import tempfile

from hypothesis import HealthCheck, settings

# Compiled control cycles go to a fresh cache, so the tests compile what they check.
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
