"""Checks a command makes before any work: its outputs, its environment."""

from __future__ import annotations

import argparse
from pathlib import Path

from catchmap.errors import CatchmapError
from catchmap.files import is_stdout


def _check_file(path: Path | None, flag: str, stdout: bool = False) -> None:
    """Refuse, before any work, an output file the policy of `catchmap.files` refuses
    (``-`` is standard output where ``stdout``)."""
    from catchmap.files import file_target, standard_output

    if stdout and is_stdout(path) and standard_output() is None:
        raise CatchmapError(f"{flag} -: standard output is closed; give a file")
    if path is None or (stdout and is_stdout(path)):
        return
    if is_stdout(path):
        raise CatchmapError(f"{flag} - (standard output) makes no sense here; give a file")
    file_target(path, flag)


IN_PLACE = ("compare", "trace")  # output folders filled in place (claimed_folder), not replaced


def _check_folder(path: Path | None, flag: str, kind: str) -> None:
    """Refuse, before any work, an output folder catchmap may not fill (`check_folder`)."""
    from catchmap.files import check_folder

    if path is not None:
        check_folder(path, kind, flag, whole=kind not in IN_PLACE)


def _check_apart(outputs: dict[str, tuple[Path | None, bool]]) -> None:
    """Refuse, before any work, outputs of one command that overlap: two that are one path,
    or one inside a folder that is replaced whole (``{flag: (path, replaced_whole)}``;
    ``-`` and None left out)."""
    given = [
        (flag, path, whole, path.resolve())
        for flag, (path, whole) in outputs.items()
        if path is not None and not is_stdout(path)
    ]
    for flag, path, whole, real in given:
        for other, other_path, _, other_real in given:
            inside = whole and real in other_real.parents
            if other != flag and (real == other_real or inside):
                where = "is" if real == other_real else "is inside"
                raise CatchmapError(
                    f"{other} {other_path} {where} {flag} {path}"
                    f"{', which is replaced whole' if inside else ''}; give them apart"
                )


def _check_environment() -> None:
    """Refuse, in one line, environment settings catchmap or MuJoCo cannot run with."""
    from catchmap.native import checked_cache_dir

    checked_cache_dir()
    try:
        import mujoco  # noqa: F401  (it reads MUJOCO_GL when first imported)
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):
            raise
        raise CatchmapError(
            f"{exc}; unset MUJOCO_GL, or set it to egl or osmesa (offscreen) or glfw"
        ) from None


def _stdout_outputs(args: argparse.Namespace) -> bool:
    """Whether an output of this command is ``-``, standard output: what the command prints
    then goes to standard error, so that standard output holds that output alone."""
    return any(is_stdout(getattr(args, flag, None)) for flag in ("json", "out"))


def _one_line(exc: Exception) -> str:
    """An error's message on one line (a file name may hold a newline, a CR, U+2028)."""
    return " ".join(str(exc).splitlines())
