"""Files written whole or not at all: a failure never leaves a half-written file behind."""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from contextlib import contextmanager, suppress
from pathlib import Path


def write_atomic(path: str | os.PathLike[str], content: str | bytes) -> None:
    """Write ``content`` to ``path`` through a temporary file and an atomic rename.

    The temporary file sits in the target's folder so that ``os.replace`` is a rename on
    one file system; it is removed if anything fails (OSError propagates).
    """
    path = Path(path)
    data = content.encode("utf-8") if isinstance(content, str) else content
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    # Mode 0o666 lets the umask set the permissions, as for a file written directly.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def make_folder(path: str | os.PathLike[str]) -> Path:
    """Create an output folder (and its parents); a failure is a one-line CatchmapError."""
    from catchmap.errors import CatchmapError

    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CatchmapError(f"cannot create output folder {path}: {exc.strerror}") from None
    return path


def write_json(path: str | os.PathLike[str], doc) -> None:
    """Write a JSON document atomically; a failure is a one-line CatchmapError."""
    import json

    from catchmap.errors import CatchmapError

    try:
        write_atomic(path, json.dumps(doc, indent=1) + "\n")
    except OSError as exc:
        raise CatchmapError(f"cannot write {path}: {exc.strerror}") from None


def read_regular(path: str | os.PathLike[str], max_bytes: int, error: type[Exception]) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``, refused before reading otherwise.

    A FIFO, a device (``/dev/zero``, also behind a symlink) or a socket is refused from its
    ``stat``, so that reading neither blocks nor fills memory; the file is opened
    non-blocking and checked again on its descriptor, in case it changed in between.

    Raises:
        error: ``"<path>: <why>; <fix>"`` for a file that is not regular or is too large.
        OSError: as ``open`` raises it (missing, unreadable, a directory).
    """
    path = Path(path)
    _check_regular(path, os.stat(path), max_bytes, error)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as f:
        _check_regular(path, os.fstat(fd), max_bytes, error)
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise error(f"{path}: grew beyond {max_bytes} bytes while being read; copy it first")
    return data


def _check_regular(path: Path, st: os.stat_result, max_bytes: int, error) -> None:
    """Refuse what a stat says is not a regular file of at most ``max_bytes``."""
    import errno
    import stat

    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    if not stat.S_ISREG(st.st_mode):
        kinds = (
            (stat.S_ISFIFO, "a FIFO"),
            (stat.S_ISCHR, "a character device"),
            (stat.S_ISBLK, "a block device"),
            (stat.S_ISSOCK, "a socket"),
        )
        kind = next((name for test, name in kinds if test(st.st_mode)), "not a plain file")
        raise error(f"{path}: is not a regular file ({kind}); pass a file saved on disk")
    if st.st_size > max_bytes:
        raise error(
            f"{path}: is {st.st_size / 2**20:.1f} MiB, more than the {max_bytes / 2**20:g} MiB "
            "such a file may hold; split it or check that it is the right file"
        )


def check_replaceable(path: str | os.PathLike[str], owned: Callable[[Path], bool]) -> Path:
    """Refuse an output folder that `replaced_folder` may not replace; its absolute path.

    It may be absent, or a folder of which every entry passes ``owned`` (files catchmap
    wrote in an earlier run); not the current folder or one above it.
    """
    from catchmap.errors import CatchmapError

    path = Path(path).resolve()
    if path == Path.cwd() or path in Path.cwd().parents:
        raise CatchmapError(f"output folder {path} holds the current folder; pass a subfolder")
    if not path.exists():
        return path
    if not path.is_dir():
        raise CatchmapError(f"output folder {path} is a file; pass a folder")
    for entry in sorted(path.iterdir()):
        if not owned(entry):
            raise CatchmapError(
                f"output folder {path} holds {entry.name}, which catchmap did not write; "
                "pass a new or empty folder, or move that file"
            )
    return path


@contextmanager
def replaced_folder(path: str | os.PathLike[str], owned: Callable[[Path], bool]):
    """A new folder to fill, which replaces ``path`` whole when the block ends without error.

    Nothing of an earlier run survives (no stale file), and a failure leaves the old folder
    as it was: the block writes into a hidden sibling, swapped in by two renames at the end
    (or removed on failure, with the parents this call created). ``path`` is checked first
    by `check_replaceable`.
    """
    import shutil

    from catchmap.errors import CatchmapError

    path = check_replaceable(path, owned)
    made = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
    make_folder(path.parent)
    tag = uuid.uuid4().hex
    new, old = path.with_name(f".{path.name}.{tag}.tmp"), path.with_name(f".{path.name}.{tag}.old")
    try:
        new.mkdir()
    except OSError as exc:
        raise CatchmapError(f"cannot create output folder {path}: {exc.strerror}") from None
    try:
        yield new
        if path.exists():
            os.rename(path, old)
        os.rename(new, path)
    except BaseException as exc:
        if old.exists() and not path.exists():
            os.rename(old, path)
        shutil.rmtree(new, ignore_errors=True)
        for folder in made:  # the parents this call created, deepest first, if still empty
            with suppress(OSError):
                folder.rmdir()
        if isinstance(exc, OSError):
            raise CatchmapError(
                f"cannot write output folder {path}: {exc.strerror or exc}"
            ) from None
        raise
    shutil.rmtree(old, ignore_errors=True)


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (figures without a display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_png(fig, dpi: float | None = None) -> bytes:
    """A matplotlib figure as PNG bytes (at ``dpi``, default the figure's); it is closed."""
    import io

    buffer = io.BytesIO()
    if dpi is None:
        fig.savefig(buffer, format="png")
    else:
        fig.savefig(buffer, format="png", dpi=dpi)
    pyplot().close(fig)
    return buffer.getvalue()


def save_figure(fig, path: str | os.PathLike[str], dpi: float | None = None) -> None:
    """Write a figure as a PNG, atomically (see :func:`write_atomic`); it is closed."""
    write_atomic(path, figure_png(fig, dpi))
