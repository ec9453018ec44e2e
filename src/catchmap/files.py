"""Where catchmap writes, and how: one policy for every output path of every command.

- **A file** is written whole or not at all (a temporary beside it, renamed over it). It
  may be absent or a regular file; a symlink is written through to its target (the link
  stays); a FIFO, a device, a socket or a folder is refused. ``-`` means standard output
  where a command says so (``--json -``).
- **A folder** catchmap fills is new, empty, or one catchmap wrote before for the same
  purpose, recognised by the marker file it leaves there (`MARKER`), never by the names of
  the files inside; a folder it replaces whole may hold only what its marker lists. Any
  other folder is refused before any work, and so is a folder that cannot be written, the
  current folder or one above it.
"""

from __future__ import annotations

import errno
import os
import stat
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

STDOUT = "-"  # an output path that means standard output, where a command allows it
MARKER = ".catchmap"  # in every folder catchmap fills: {"written_by": "catchmap", "kind": ...}


_kept_stdout: list = []  # where `-` writes while `standard_output_kept` is in force
_interrupted: list[bool] = [False]  # a Ctrl-C or SIGTERM came (see `signals_latched`)
_latching: list[bool] = [False]  # `signals_latched` is in force


class Signalled(KeyboardInterrupt):
    """What a Ctrl-C or SIGTERM raises while `signals_latched` is in force: a
    KeyboardInterrupt to every caller. Its own class, because CPython marks an exact
    KeyboardInterrupt that leaves code an extension runs through ``PyRun_String`` as
    unhandled and then ends the process by SIGINT after it was caught (status -2, not
    the 130 `catchmap.cli.main` returned; seen in 1 run of 40)."""


@contextmanager
def signals_latched() -> Iterator[None]:
    """While in force, SIGINT and SIGTERM raise `Signalled` and are latched. An extension
    may swallow the exception on its way (CasADi's SWIG wrappers do, in a property they
    read; CPython drops it in a finalizer), so the latch stops the work anyway: no output
    is committed after it (`write_atomic`, `replaced_folder`), a campaign stops at its
    next finished throw, and leaving the block raises it. Nested use is the outer one's;
    outside the main thread (where signals cannot be handled) it does nothing."""
    import signal
    import threading

    if _latching[0] or threading.current_thread() is not threading.main_thread():
        yield
        return

    def latch(signum, frame):
        _interrupted[0] = True
        raise Signalled

    signals = (signal.SIGINT, signal.SIGTERM)
    _interrupted[0] = False
    _latching[0] = True
    before = []
    try:
        before.extend(signal.signal(signum, latch) for signum in signals)
        yield
        raise_if_interrupted()
    finally:
        _latching[0] = _interrupted[0] = False  # first: a second signal may come below
        for signum, handler in zip(signals, before, strict=False):
            signal.signal(signum, handler)


def raise_if_interrupted() -> None:
    """Raise `Signalled` if a signal came while `signals_latched` is in force, even one
    whose exception was swallowed: called before each commit and each next throw."""
    if _interrupted[0]:
        raise Signalled


@contextmanager
def standard_output_kept(keep: bool = True) -> Iterator[None]:
    """While in force (and ``keep``), what is printed goes to standard error and standard
    output is kept for the outputs written to ``-``: ``catchmap eval --json - | jq``."""
    from contextlib import redirect_stdout

    if not keep:
        yield
        return
    _kept_stdout.append(sys.stdout)
    try:
        with redirect_stdout(sys.stderr):
            yield
    finally:
        _kept_stdout.pop()


def standard_output():
    """Where ``-`` writes: standard output as the command found it (None: closed)."""
    return _kept_stdout[-1] if _kept_stdout else sys.stdout


def is_stdout(path) -> bool:
    """Whether an output path is ``-``, standard output."""
    return path is not None and os.fspath(path) == STDOUT


def _error(message: str):
    from catchmap.errors import CatchmapError

    return CatchmapError(message)


def _kind_of(st: os.stat_result) -> str | None:
    """What a stat says a non-regular, non-folder entry is (None for a regular file)."""
    kinds = (
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISDIR, "a folder"),
    )
    if stat.S_ISREG(st.st_mode):
        return None
    return next((name for test, name in kinds if test(st.st_mode)), "not a plain file")


def _writable(path: Path, folder: bool = False) -> bool:
    """Whether ``path`` may be written: the system says so and its mode has a write bit
    (a folder or file a user made read-only stays so, even for root, who may write
    anything)."""
    mode = os.W_OK | (os.X_OK if folder else 0)
    return os.access(path, mode) and bool(os.stat(path).st_mode & 0o222)


def _through_special(path: Path) -> bool:
    """Whether ``path`` or a symlink it leads through is in /proc (``/dev/stdout`` is a
    link to ``/proc/self/fd/1``, which leads to whatever standard output is: a terminal, a
    pipe, or a file that replacing would unlink from the shell's redirection)."""
    current = os.path.abspath(path)
    for _ in range(40):
        if current.startswith("/proc/"):
            return True
        if not os.path.islink(current):
            return False
        current = os.path.normpath(os.path.join(os.path.dirname(current), os.readlink(current)))
    return False


def file_target(path: str | os.PathLike[str], flag: str = "output") -> Path:
    """The file an output path writes: the path, or a symlink's final target.

    Raises:
        CatchmapError: the target is not a regular file (a FIFO, a device, a socket, a
            folder), a symlink loops or dangles into a missing folder, or the folder it
            would be written in is missing or cannot be written.
    """
    given = Path(path)
    if os.fspath(path) in ("", STDOUT):
        raise _error(f"{flag} {os.fspath(path)!r} is not a file path; give a file")
    if _through_special(given):
        raise _error(
            f"{flag} {given} leads into /proc (a process's stream, not a file); give a file, "
            "or - where the flag allows, for standard output"
        )
    try:
        st = os.stat(given)  # what the path leads to, through its symlinks
    except FileNotFoundError:
        st = None
    except OSError as exc:  # a loop of symlinks, a name too long, a file as a folder
        raise _error(f"{flag} {given}: {exc.strerror}; give another path") from None
    target = Path(os.path.realpath(given))
    if st is not None:
        kind = _kind_of(st)
        if kind is not None:
            stream = stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode)
            hint = " (or -, where the flag allows, for standard output)" if stream else ""
            raise _error(f"{flag} {given} is {kind}; give a regular file{hint}")
        if not _writable(target):
            raise _error(f"{flag} {given} cannot be written (read-only); give another path")
    folder = target.parent
    if not folder.is_dir():
        raise _error(f"{flag} {given}: its folder {folder} does not exist; create it first")
    if not _writable(folder, folder=True):
        raise _error(f"{flag} {given}: its folder {folder} cannot be written (read-only)")
    return target


def write_atomic(path: str | os.PathLike[str], content: str | bytes) -> None:
    """Write ``content`` to ``path`` whole, or not at all (see the module's policy).

    ``-`` writes to standard output. Otherwise a temporary file in the target's folder
    (a symlink's target: the link is written through, not replaced) is renamed over it by
    ``os.replace``, keeping an existing file's permissions; it is removed if anything
    fails.

    Raises:
        CatchmapError: the path breaks the policy (`file_target`).
        OSError: the write itself failed (a full disk), the first error, not a later one.
    """
    data = content.encode("utf-8") if isinstance(content, str) else content
    if is_stdout(path):
        out = standard_output()
        if out is None:
            raise _error("standard output is closed; give a file instead of -")
        out.write(data.decode("utf-8", errors="replace"))
        out.flush()
        return
    target = file_target(path)
    tmp = target.with_name(f".{target.name}.{uuid.uuid4().hex}.tmp")
    # Mode 0o666 lets the umask set the permissions, as for a file written directly.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        try:
            with suppress(FileNotFoundError):
                os.chmod(fd, stat.S_IMODE(os.stat(target).st_mode))
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)
        raise_if_interrupted()
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json(path: str | os.PathLike[str], doc) -> None:
    """Write a JSON document whole (``-``: to standard output); a failure is a one-line
    CatchmapError."""
    import json

    try:
        write_atomic(path, json.dumps(doc, indent=1) + "\n")
    except OSError as exc:
        raise _error(f"cannot write {path}: {exc.strerror or exc}") from None


def make_folder(path: str | os.PathLike[str]) -> Path:
    """Create a folder (and its parents) inside one catchmap owns; a failure is a one-line
    CatchmapError."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _error(f"cannot create output folder {path}: {exc.strerror}") from None
    return path


def _marker(path: Path) -> dict | None:
    """A folder's marker: ``{"written_by": "catchmap", "kind": str, "entries": [names] or
    null}`` (None: no readable marker). ``entries`` lists what a folder replaced whole
    holds; a folder filled in place has none."""
    import json

    marker = path / MARKER
    try:
        if marker.is_symlink() or not marker.is_file() or marker.stat().st_size > 2**27:
            return None
        doc = json.loads(marker.read_text("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not (isinstance(doc, dict) and doc.get("written_by") == "catchmap"):
        return None
    entries = doc.get("entries")
    ok = isinstance(doc.get("kind"), str) and (
        entries is None or (isinstance(entries, list) and all(isinstance(e, str) for e in entries))
    )
    return doc if ok else None


def marked_kind(path: Path) -> str | None:
    """The purpose a folder's marker names (None: no readable marker)."""
    doc = _marker(path)
    return None if doc is None else doc["kind"]


def _write_marker(folder: Path, kind: str, entries: list[str] | None) -> None:
    import json

    doc = {"written_by": "catchmap", "kind": kind, "entries": entries}
    write_atomic(folder / MARKER, json.dumps(doc) + "\n")


def _entries(folder: Path) -> tuple[list[str], list[str]]:
    """Every entry under ``folder``, folders and files, as paths relative to it (symlinks
    not followed) but for its own marker; and the subfolders among them that carry a
    marker of their own (a report inside a demo), whose insides their marker answers for."""
    found, nested = [], []
    for root, dirs, files in os.walk(folder, followlinks=False):
        base = Path(root).relative_to(folder)
        marked = [d for d in dirs if _marker(Path(root) / d) is not None]
        nested += [(base / d).as_posix() for d in marked]
        found += [(base / name).as_posix() for name in dirs + files]
        dirs[:] = [d for d in dirs if d not in marked]
    return sorted(name for name in found if name != MARKER), nested


def _foreign(path: Path, kind: str, given: Path, flag: str) -> None:
    """Refuse a folder holding what catchmap did not write for ``kind``: anything, without a
    marker; an entry, at any depth, that a whole folder's marker does not list."""
    if not any(path.iterdir()):
        return
    marker = _marker(path)
    if marker is None:
        names = sorted(entry.name for entry in path.iterdir())
        first = next((name for name in names if name != MARKER), names[0])
        raise _error(
            f"{flag} {given} holds {first}, which catchmap did not write; pass a new or empty "
            f"folder, or move that file (catchmap marks the folders it fills with a {MARKER} "
            "file; one written by an earlier version has none: remove it)"
        )
    if marker["kind"] != kind:
        raise _error(
            f"{flag} {given} holds catchmap's {marker['kind']} output, not {kind} output; "
            "pass another folder"
        )
    if marker["entries"] is not None:
        listed = set(marker["entries"])
        found, nested = _entries(path)
        extra = [name for name in found if name not in listed]
        if extra:
            raise _error(
                f"{flag} {given} holds {extra[0]}, which catchmap did not write; pass a new "
                "or empty folder, or move that file"
            )
        for name in nested:
            inner = path / name
            _foreign(inner, _marker(inner)["kind"], given / name, flag)


def check_folder(
    path: str | os.PathLike[str], kind: str, flag: str = "output folder", whole: bool = True
) -> Path:
    """Refuse, before any work, an output folder catchmap may not fill; its absolute path
    (a symlink's target).

    It may be absent (its nearest existing parent writable), empty, or marked by catchmap
    for the same ``kind`` of output, holding (at any depth) only what the marker lists
    where catchmap replaces it ``whole`` (anything, where it fills it in place); it may
    not be a file, read-only (nor its parent, where replaced whole), the current folder or
    one above it.
    """
    if os.fspath(path) in ("", STDOUT):
        raise _error(f"{flag} {os.fspath(path)!r} is not a folder path; give a folder")
    given = Path(path)
    try:
        return _checked_folder(given, kind, flag, whole)
    except OSError as exc:  # a name too long, a permission, a folder changing under us
        raise _error(f"{flag} {given}: {exc.strerror or exc}; give another path") from None


def _checked_folder(given: Path, kind: str, flag: str, whole: bool) -> Path:
    if given.is_symlink():
        try:
            os.stat(given)
        except OSError as exc:  # a link to nothing, or a loop of links
            raise _error(
                f"{flag} {given} is a symlink that leads nowhere ({exc.strerror}); "
                "create its target folder or give another path"
            ) from None
    path = Path(os.path.realpath(given))
    cwd = Path.cwd().resolve()
    if path == cwd or path in cwd.parents:
        raise _error(f"{flag} {given} holds the current folder; pass a subfolder")
    if path.exists() and not path.is_dir():
        raise _error(f"{flag} {given} is a file; pass a folder")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise _error(f"{flag} {given}: {existing} is a file, not a folder; pass another path")
    if not _writable(existing, folder=True):
        what = "is read-only" if existing == path else f"is in {existing}, which is read-only"
        raise _error(f"{flag} {given} {what}; make it writable or pass another folder")
    if existing == path:
        if whole and not _writable(path.parent, folder=True):
            raise _error(
                f"{flag} {given} is in {path.parent}, which is read-only (the folder is "
                "replaced whole there); make it writable or pass another folder"
            )
        _foreign(path, kind, given, flag)
    return path


def claimed_folder(path: str | os.PathLike[str], kind: str, flag: str = "output folder") -> Path:
    """An output folder filled in place (streams kept if the run stops): checked by
    `check_folder`, created, and marked for ``kind``; its absolute path."""
    path = check_folder(path, kind, flag, whole=False)
    make_folder(path)
    marker = _marker(path)
    if marker is None or marker["entries"] is not None:
        try:
            _write_marker(path, kind, None)
        except OSError as exc:
            raise _error(f"cannot write output folder {path}: {exc.strerror}") from None
    return path


@contextmanager
def replaced_folder(
    path: str | os.PathLike[str], kind: str, flag: str = "output folder"
) -> Iterator[Path]:
    """A new folder to fill, which replaces ``path`` whole when the block ends without error.

    Nothing of an earlier run survives (no stale file), and a failure or an interruption
    leaves the old folder as it was: the block writes into a hidden sibling, marked at the
    end for ``kind`` with every entry it holds, swapped in by two renames (or removed on
    failure, with the parents this call created), with the old folder's permissions.
    ``path`` is checked by `check_folder` first and again just before the swap: a file
    added to it meanwhile is never removed (the run is refused instead).
    """
    import shutil

    given = path
    path = check_folder(path, kind, flag)
    made = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
    make_folder(path.parent)
    tag = uuid.uuid4().hex
    new, old = path.with_name(f".{path.name}.{tag}.tmp"), path.with_name(f".{path.name}.{tag}.old")
    try:
        new.mkdir()
    except OSError as exc:
        raise _error(f"cannot create output folder {path}: {exc.strerror}") from None
    try:
        yield new
        raise_if_interrupted()
        _write_marker(new, kind, _entries(new)[0])
        if path.exists():
            check_folder(given, kind, flag)  # nothing of the user's appeared meanwhile
            os.chmod(new, stat.S_IMODE(os.stat(path).st_mode))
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
            raise _error(f"cannot write output folder {path}: {exc.strerror or exc}") from None
        raise
    shutil.rmtree(old, ignore_errors=True)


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
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    kind = _kind_of(st)
    if kind is not None:
        raise error(f"{path}: is not a regular file ({kind}); pass a file saved on disk")
    if st.st_size > max_bytes:
        raise error(
            f"{path}: is {st.st_size / 2**20:.1f} MiB, more than the {max_bytes / 2**20:g} MiB "
            "such a file may hold; split it or check that it is the right file"
        )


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
