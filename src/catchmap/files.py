"""Files written whole or not at all: a failure never leaves a half-written file behind."""

from __future__ import annotations

import os
import uuid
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
