"""Errors a user can cause, rooted in one base class so the CLI can report them in one line."""


class CatchmapError(Exception):
    """Base class of every error catchmap raises on purpose."""


class Interrupted(CatchmapError):
    """Ctrl-C or SIGTERM ended the work; the message says what was kept (status 130)."""


class ThrowFileError(CatchmapError):
    """A throw file is malformed, too short, or cannot be read."""


class InvalidParameter(CatchmapError, ValueError):
    """A parameter is out of its valid range."""


class UnreachableThrow(CatchmapError):
    """A throw cannot be aimed at, or never reaches, the catching region."""


class MappingError(CatchmapError):
    """The mapping cannot be evaluated: the inverse of l_c did not converge, or bad input."""


class SimulationError(CatchmapError):
    """A throw that cannot be simulated: MuJoCo found the scene unstable and reset it, the
    loop did not end within its steps, or a recorded flight is no ball's."""


class MappingFileError(CatchmapError):
    """A learned mapping file is unreadable, or was made for another arm or profile."""
