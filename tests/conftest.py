import os
import tempfile

# Compiled control cycles go to a fresh cache, so the tests compile what they check.
os.environ["CATCHMAP_CACHE"] = tempfile.mkdtemp(prefix="catchmap-test-cache-")

# catchmap chooses MuJoCo's OpenGL backend on import; it must come before any `import mujoco`.
import catchmap  # noqa: F401
