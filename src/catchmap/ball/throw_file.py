"""Throw files: CSV recordings of a ball flight, read into and written from `Throw` (DESIGN §3).

A throw file is UTF-8 text::

    # catchmap throw: seed0-3
    # aim: 0.45 0.1 0.9
    t,x,y,z
    0.0,1.8,0.05,1.2
    0.00333,,,
    ...

Lines starting with ``#`` before the header are comments; ``# aim: x y z`` among them
restores `Throw.p_aim` in [m]. The header is ``t,x,y,z`` (cells compared stripped and
case-insensitively); further columns are allowed and ignored. Each row is one sample: time
in [s], ball centre in [m] in the world frame. A missing sample keeps its time and leaves
x, y, z empty; a row with only some of x, y, z empty is missing too, since that is what a
tracker losing the ball writes. Blank lines may end the file.

What a ball flight can be bounds the file, so that a wrong file is refused at once with a
hint rather than simulated for minutes: at most `MAX_FILE_BYTES`, a regular file (not a
FIFO or a device), one flight of at most `MAX_DURATION_S` sampled at least every
`MAX_STEP_S` (a median step), positions and the aim point within `MAX_EXTENT_M` of the
world origin. Times in milliseconds or positions in millimetres break these bounds and are
named as such. Every number is read by `catchmap.reading.parse_float`.
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
import unicodedata
from pathlib import Path

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.errors import ThrowFileError
from catchmap.files import read_regular, write_atomic
from catchmap.reading import parse_float

MIN_SAMPLES = 10
"""Fewest valid (non-missing) samples a throw file must hold."""

MAX_FILE_BYTES = 8 * 2**20
"""Largest throw file [bytes]: a minute at 1 kHz with extra columns fits; a flight lasts
seconds."""

MAX_DURATION_S = 20.0
"""Longest span of a throw file's times [s]; the longest generated flight lasts 1.2 s."""

MAX_STEP_S = 0.1
"""Largest median time between samples [s] (10 Hz); trackers record at 30 Hz or more."""

MAX_EXTENT_M = 100.0
"""Largest |x|, |y| or |z| of a sample [m]; the arm reaches about a metre."""

HEADER = ("t", "x", "y", "z")

_AIM = re.compile(r"#\s*aim\s*:(.*)", re.IGNORECASE)
_MISSING_HINT = "a missing sample is a row with its time and empty x,y,z, e.g. '0.25,,,'"


def read_throw(path: str | os.PathLike[str]) -> Throw:
    """Read one throw file.

    Args:
        path: the CSV file.

    Returns:
        The throw, named after the file stem: `t_s` in [s] shape (n,), `p_world` in [m]
        shape (n, 3) with NaN rows for missing samples, `p_aim` in [m] shape (3,) from an
        ``# aim:`` comment or None.

    Raises:
        ThrowFileError: the file cannot be read, is not UTF-8, its name is not UTF-8 text or
            holds a control character (see `name_problem`), or it is malformed; the
            one-line message names the file, the line and the fix.
    """
    path = Path(path)
    _check_name(path)
    lines = _read_lines(path)
    header, p_aim = _preamble(path, lines)
    t_s, p_world = _samples(path, lines, header)
    n_valid = sum(not math.isnan(p[0]) for p in p_world)
    if n_valid < MIN_SAMPLES:
        raise _error(
            path,
            None,
            f"has {n_valid} valid sample(s) but a throw needs at least {MIN_SAMPLES}; "
            "record a longer flight or pick another file",
        )
    slow = _step_problem(float(np.median(np.diff(t_s))))
    if slow:
        raise _error(path, None, slow)
    return Throw(
        t_s=np.array(t_s, dtype=float),
        p_world=np.array(p_world, dtype=float).reshape(-1, 3),
        name=path.stem,
        p_aim=p_aim,
    )


def _preamble(path: Path, lines: list[str]) -> tuple[int, np.ndarray | None]:
    """The header's index (checked), and the aim point of an ``# aim:`` comment above it."""
    p_aim: np.ndarray | None = None
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        match = _AIM.match(lines[i].strip())
        if match:
            p_aim = _parse_aim(path, i + 1, match.group(1))
        i += 1
    if i == len(lines):
        if any(line.strip() for line in lines):
            raise _error(path, None, "has comments but no header; add the line 't,x,y,z'")
        raise _error(
            path, None, "is empty; a throw file is a header 't,x,y,z' then one row per sample"
        )
    _check_header(path, i + 1, lines[i])
    return i, p_aim


def _samples(path: Path, lines: list[str], header: int):
    """The rows after the header: times [s] and positions [m] (NaN for missing samples)."""
    t_s: list[float] = []
    p_world: list[tuple[float, float, float]] = []
    t_prev_text = ""
    blank_at: int | None = None
    for number, line in enumerate(lines[header + 1 :], start=header + 2):
        if not line.strip():
            blank_at = blank_at or number
            continue
        if blank_at is not None:
            raise _error(path, blank_at, f"blank line between samples; remove it ({_MISSING_HINT})")
        cells = _cells(path, number, line)
        t = _parse_cell(path, number, "t", cells[0])
        if t_s and not t > t_s[-1]:
            raise _error(
                path,
                number,
                f"time {cells[0]} is not after the previous sample's {t_prev_text}; "
                "samples must be in strictly increasing time order",
            )
        long = _span_problem(t - t_s[0]) if t_s else None
        if long:
            raise _error(path, number, f"time {cells[0]}: {long}")
        t_s.append(t)
        p_world.append(_position(path, number, cells))
        t_prev_text = cells[0]
    return t_s, p_world


def _cells(path: Path, number: int, line: str) -> list[str]:
    """The cells of one sample row, with at least a time and three coordinates."""
    if line.lstrip().startswith("#"):
        raise _error(path, number, "comments ('#') are allowed only before the header")
    cells = [cell.strip() for cell in line.split(",")]
    if len(cells) < len(HEADER):
        raise _error(
            path,
            number,
            f"{len(cells)} cell(s) but a row needs at least 4 (t,x,y,z); {_MISSING_HINT}",
        )
    if not cells[0]:
        raise _error(
            path,
            number,
            f"the time cell is empty; every row needs its time in [s] ({_MISSING_HINT})",
        )
    return cells


def _position(path: Path, number: int, cells: list[str]) -> tuple[float, float, float]:
    """A row's position [m], NaN where the sample is missing."""
    xyz = [
        _parse_cell(path, number, name, cell) if cell else math.nan
        for name, cell in zip(HEADER[1:], cells[1:4], strict=True)
    ]
    for name, cell, value in zip(HEADER[1:], cells[1:4], xyz, strict=True):
        far = _extent_problem(abs(value))
        if far:
            raise _error(path, number, f"{name} cell {cell!r}: {far}")
    if any(math.isnan(v) for v in xyz):
        xyz = [math.nan] * 3
    return (xyz[0], xyz[1], xyz[2])


def read_throws(path: str | os.PathLike[str]) -> list[Throw]:
    """Read a throw file, or every ``*.csv`` file of a directory in order of name.

    The extension is matched in any case (``B.CSV`` is read). Hidden files (``.name.csv``)
    are skipped: they are editor or OS leftovers, such as macOS's binary ``._name.csv``.
    So are folders. Anything else named so is read, and refused if it is not a throw file
    (a FIFO, a link to a device), rather than skipped in silence.

    A throw is named after its file's stem, and its name keys its trace file and its noise
    seed: two files whose stems are the same but for case or Unicode normalization
    (``a.csv`` and ``a.CSV``, ``A.csv``) are refused, not read as two throws of one name.

    Args:
        path: a CSV file or a directory.

    Returns:
        The throws, one per file.

    Raises:
        ThrowFileError: the path does not exist or cannot be looked at (a name too long,
            a loop of symlinks, a file as a folder), it is not UTF-8 text, the directory
            cannot be listed or holds no CSV file, a file name that `name_problem` refuses,
            or two files of one throw name, or a file is refused by `read_throw`.
    """
    path = Path(path)
    _check_name(path, folder=True)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise _error(
            path, None, "does not exist; pass a throw file (.csv) or a directory"
        ) from None
    except OSError as e:  # a name too long, a loop of symlinks, a file as a folder
        raise _error(path, None, os_problem(e)) from None
    if not stat.S_ISDIR(st.st_mode):
        return [read_throw(path)]
    try:
        with os.scandir(path) as listing:
            entries = [
                Path(path, entry.name)
                for entry in listing
                if _suffix(entry.name) == ".csv"
                and not entry.name.startswith(".")
                and not _is_folder(entry)
            ]
    except OSError as e:
        raise _error(path, None, os_problem(e, "listed")) from None
    files = sorted(entries, key=lambda p: p.name)
    if not files:
        raise _error(
            path,
            None,
            "is a directory with no .csv file; put throw files there or pass one file",
        )
    for p in files:  # every name, before any file is read
        _check_name(p)
    _check_names(path, files)
    return [read_throw(p) for p in files]


def _suffix(name: str) -> str:
    """A file name's extension in lower case (``B.CSV``: ``.csv``), as `Path.suffix`."""
    return Path(name).suffix.lower()


def _is_folder(entry: os.DirEntry) -> bool:
    """Whether a listed entry is a folder (a symlink to one too); one that cannot be
    looked at (a folder that may be listed but not entered) is not, and is refused when
    read, with the reason."""
    try:
        return entry.is_dir()
    except OSError:
        return False


_LINE_BREAKS = ("Cc", "Zl", "Zp")
"""Unicode categories that break a line or are not text: controls (newline, CR, tab, NEL),
the line and paragraph separators (U+2028, U+2029)."""


def name_problem(path: str | os.PathLike[str], folder: bool = False) -> str | None:
    """Why ``path`` cannot name a throw file or a recording, or None: ``"<what>; <fix>"``.

    The file name names the throw (or a recording's flights), and that name is encoded as
    UTF-8 into digests, noise seeds, trace and throw files and pages: it must be UTF-8 text
    (a name the file system holds as other bytes is decoded by Python with surrogate
    escapes, which cannot be encoded back) and hold no control character or line break
    (category Cc, Zl or Zp: newline, CR, tab, NEL, U+2028), which would break the one-line
    outputs that name it. The folders above it must be UTF-8 text too, since the path is
    printed and written in results. ``folder``: the path is a folder of throw files, whose
    own name names no throw, so only its UTF-8 is checked.
    """
    path = Path(path)
    if not _is_utf8(os.fspath(path)):
        part = next((p for p in reversed(path.parts) if not _is_utf8(p)), path.name)
        what = "name" if part == path.name else f"folder {part!r} in its path"
        return f"the {what} is not valid UTF-8 text; rename it in UTF-8"
    if folder:
        return None
    bad = next((c for c in path.name if unicodedata.category(c) in _LINE_BREAKS), None)
    if bad is not None:
        return (
            f"the file name holds the control character {bad!r} (U+{ord(bad):04X}), which "
            "would break the lines that name its throw; rename the file without it"
        )
    return None


def _is_utf8(text: str) -> bool:
    """Whether ``text`` encodes as UTF-8 (holds no lone surrogate)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _check_name(path: Path, folder: bool = False) -> None:
    """Refuse a path that `name_problem` refuses."""
    problem = name_problem(path, folder)
    if problem:
        raise _error(path, None, problem)


def os_problem(exc: OSError, action: str = "read") -> str:
    """What an ``OSError`` from opening, listing or looking at a path means, with the fix:
    ``"<what>; <fix>"`` (``action``: ``read`` or ``listed``)."""
    why = exc.strerror or str(exc)
    code = exc.errno
    if code == errno.ENOENT:
        return "does not exist; check the path"
    if code == errno.EISDIR:
        return "is a directory; pass a file"
    if code == errno.ENAMETOOLONG:
        return (
            f"cannot be {action} ({why}): a name in the path is longer than the file "
            "system allows (255 bytes); shorten the path"
        )
    if code == errno.ELOOP:
        return f"cannot be {action} ({why}): its symlinks loop; fix or remove the link"
    if code == errno.ENOTDIR:
        return (
            f"cannot be {action} ({why}): a part of the path is a file, not a folder; "
            "check the path"
        )
    if code in (errno.EACCES, errno.EPERM):
        return f"cannot be {action} ({why}); check its permissions"
    return f"cannot be {action} ({why}); check the path"


def _check_names(folder: Path, files: list[Path]) -> None:
    """Refuse two files of one throw name, compared as a case-insensitive file system would."""
    seen: dict[str, Path] = {}
    for p in files:
        key = unicodedata.normalize("NFC", p.stem).casefold()
        if key in seen:
            raise _error(
                folder,
                None,
                f"{seen[key].name!r} and {p.name!r} give one throw name ({key!r}, ignoring "
                "case), which names a throw's trace file and seeds its noise; rename or "
                "remove one",
            )
        seen[key] = p


def write_throw(path: str | os.PathLike[str], throw: Throw, *, comment: str | None = None) -> None:
    """Write a throw file atomically, so that a failure leaves no half-written file.

    Floats are written with `repr`, which reads back bit for bit. A sample whose position
    has any NaN is written as missing (empty x, y, z), which is how `read_throw` would read
    it anyway. The name, the optional comment and `throw.p_aim` go in ``#`` lines above the
    header.

    Args:
        path: the CSV file to create or replace.
        throw: the throw; `t_s` in [s] finite and strictly increasing, `p_world` in [m]
            finite or NaN, at least `MIN_SAMPLES` valid samples, so that the file reads back.
        comment: free text for the header comments; each of its lines becomes a ``#`` line.

    Raises:
        ThrowFileError: the throw could not be read back (inf, unordered times, too few
            samples, mismatched shapes) or the file cannot be written.
    """
    path = Path(path)
    text = _format(path, throw, comment)
    try:
        write_atomic(path, text)
    except OSError as e:
        raise _error(
            path,
            None,
            f"cannot be written ({e.strerror}); check that its folder exists and is writable",
        ) from e


def _format(path: Path, throw: Throw, comment: str | None) -> str:
    """The text of the throw file, after checking that it would read back."""
    t_s = throw.t_s
    p_world = throw.p_world
    if t_s.ndim != 1 or len(t_s) != len(p_world):
        raise _error(
            path,
            None,
            f"cannot be written: t_s has shape {t_s.shape} but p_world "
            f"{p_world.shape}; give one time per sample",
        )
    if not np.all(np.isfinite(t_s)):
        raise _error(
            path, None, "cannot be written: t_s has NaN or inf; every sample needs a finite time"
        )
    if np.any(np.diff(t_s) <= 0.0):
        k = int(np.argmax(np.diff(t_s) <= 0.0)) + 1
        raise _error(
            path,
            None,
            f"cannot be written: sample {k} at t = {t_s[k]!r} s is not "
            "after the previous one; sort the samples by time",
        )
    if np.any(np.isinf(p_world)):
        k = int(np.argmax(np.isinf(p_world).any(axis=1)))
        raise _error(
            path,
            None,
            f"cannot be written: p_world is infinite at sample {k}; mark a missing sample with NaN",
        )
    if throw.p_aim is not None and not np.all(np.isfinite(throw.p_aim)):
        raise _error(path, None, "cannot be written: p_aim is not finite")
    missing = np.isnan(p_world).any(axis=1)
    n_valid = int(np.count_nonzero(~missing))
    if n_valid < MIN_SAMPLES:
        raise _error(
            path,
            None,
            f"cannot be written: {n_valid} valid sample(s) but a throw "
            f"file needs at least {MIN_SAMPLES}",
        )
    unfit = _bounds_problem(t_s, p_world[~missing])
    if unfit:
        raise _error(path, None, f"cannot be written: {unfit}")
    _check_texts(path, throw.name, comment)

    out: list[str] = []
    if throw.name:
        out.append(f"# catchmap throw: {' '.join(throw.name.splitlines())}")
    if comment is not None:
        out.extend(f"# {line}".rstrip() for line in comment.splitlines())
    # Written last so that it wins over an 'aim:' line in the comment (the last one is read).
    if throw.p_aim is not None:
        out.append("# aim: " + " ".join(repr(float(v)) for v in throw.p_aim))
    out.append(",".join(HEADER))
    for t, p, gone in zip(t_s.tolist(), p_world.tolist(), missing.tolist(), strict=True):
        out.append(f"{t!r},,," if gone else f"{t!r},{p[0]!r},{p[1]!r},{p[2]!r}")
    return "\n".join(out) + "\n"


def _check_texts(path: Path, name: str, comment: str | None) -> None:
    """Refuse to write a throw whose name or comment is not valid UTF-8 text."""
    for what, text in (("name", name), ("comment", comment)):
        if text and not _is_utf8(text):
            raise _error(
                path, None, f"cannot be written: the throw's {what} is not valid UTF-8 text"
            )


def _read_lines(path: Path) -> list[str]:
    """The lines of a UTF-8 file, a leading byte-order mark dropped."""
    try:
        raw = read_regular(path, MAX_FILE_BYTES, ThrowFileError)
    except FileNotFoundError as e:
        raise _error(path, None, "does not exist; check the path") from e
    except IsADirectoryError as e:
        raise _error(
            path, None, "is a directory; pass a .csv file, or read the directory with read_throws"
        ) from e
    except OSError as e:
        raise _error(path, None, os_problem(e)) from e
    try:
        # utf-8-sig because spreadsheet programs start their CSV exports with a BOM.
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise _error(
            path, line, f"is not UTF-8 text (byte 0x{raw[e.start]:02x}); save the file as UTF-8"
        ) from e
    return text.splitlines()


def _check_header(path: Path, number: int, line: str) -> None:
    """Refuse a header line that does not start with t,x,y,z."""
    cells = tuple(cell.strip().lower() for cell in line.split(","))
    if cells[: len(HEADER)] != HEADER:
        raise _error(
            path,
            number,
            f"header is {line.strip()!r} but must start with 't,x,y,z' (time [s], position "
            "[m] in the world frame); extra columns may follow",
        )


def _parse_cell(path: Path, number: int, column: str, cell: str) -> float:
    """A finite float from a non-empty cell; its range is checked by the caller, whose hint
    depends on the value (a unit)."""
    return parse_float(
        cell,
        f"{_shown(path)} line {number}: {column} cell",
        -math.inf,
        math.inf,
        ThrowFileError,
        f"write numbers only ({_MISSING_HINT})",
    )


def _parse_aim(path: Path, number: int, text: str) -> np.ndarray:
    """The aim point in [m] from the text after ``# aim:``, within `MAX_EXTENT_M`."""
    cells = [c for c in re.split(r"[\s,]+", text.strip()) if c]
    fix = "write '# aim: x y z' in [m]"
    if len(cells) != 3:
        raise _error(path, number, f"aim comment {text.strip()[:60]!r} is not three numbers; {fix}")
    where = f"{_shown(path)} line {number}: aim comment"
    p_aim = np.array(
        [parse_float(c, where, -math.inf, math.inf, ThrowFileError, fix) for c in cells]
    )
    far = _extent_problem(float(np.max(np.abs(p_aim))))
    if far:
        raise _error(path, number, f"aim comment {text.strip()[:60]!r}: {far}")
    return p_aim


def _bounds_problem(t_s: np.ndarray, p_valid: np.ndarray) -> str | None:
    """Why samples (times [s] (n,), n >= 2; valid positions [m] (k, 3)) would not read
    back as a flight, or None."""
    return (
        _span_problem(float(t_s[-1] - t_s[0]))
        or _step_problem(float(np.median(np.diff(t_s))))
        or _extent_problem(float(np.max(np.abs(p_valid), initial=0.0)))
    )


def _span_problem(span_s: float) -> str | None:
    """Why times spanning ``span_s`` [s] are not one flight in seconds, or None."""
    said = (
        f"the samples span {span_s:.4g} s but a throw file holds one flight of at most "
        f"{MAX_DURATION_S:g} s; "
    )
    return _seconds_problem(span_s, MAX_DURATION_S, said)


def _step_problem(step_s: float) -> str | None:
    """Why samples ``step_s`` [s] apart (median) are not a tracker's, or None."""
    said = (
        f"samples are {step_s:.4g} s apart (median) but a tracker records at least every "
        f"{MAX_STEP_S:g} s; "
    )
    return _seconds_problem(step_s, MAX_STEP_S, said)


def _seconds_problem(value_s: float, limit_s: float, said: str) -> str | None:
    """``said`` with a unit hint where ``value_s`` exceeds ``limit_s`` [s], else None."""
    if value_s <= limit_s:
        return None
    return said + _unit_hint(value_s / 1000.0 <= limit_s, "times", "milliseconds", "[s]")


def _extent_problem(distance_m: float) -> str | None:
    """Why a coordinate of ``distance_m`` [m] (absolute) is not near the arm, or None."""
    if not distance_m > MAX_EXTENT_M:
        return None
    return f"{distance_m:.4g} m is farther than {MAX_EXTENT_M:g} m from the world origin; " + (
        _unit_hint(distance_m / 1000.0 <= MAX_EXTENT_M, "positions", "millimetres", "[m]")
    )


def _unit_hint(scaled_fits: bool, what: str, unit: str, wanted: str) -> str:
    """The fix: divide by 1000 when that makes the numbers fit, else check the file."""
    if scaled_fits:
        return f"the {what} look like {unit}: write them in {wanted} (divide by 1000)"
    return f"check the file's {what}; they must be in {wanted}"


def _shown(path: Path) -> str:
    """The path as a message names it: as written, or quoted where it holds a line break or
    another character that is not printable, so that the message stays one line."""
    text = str(path)
    return text if text.isprintable() else repr(text)


def _error(path: Path, line: int | None, what: str) -> ThrowFileError:
    """A ThrowFileError whose one-line message starts with the file and the line."""
    where = f"{_shown(path)} line {line}" if line is not None else _shown(path)
    return ThrowFileError(f"{where}: {what}")
