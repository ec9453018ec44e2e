# catchmap chooses MuJoCo's OpenGL backend on import; it must come before any `import mujoco`.
import catchmap  # noqa: F401
