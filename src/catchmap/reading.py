"""Numbers and JSON from files, read through one bounded reader.

Every number catchmap reads from a file a user gave (a throw CSV, a mocap TSV, a mapping,
a results JSON, a campaign stream) comes through here: JSON with no NaN or Infinity, no
integer longer than `MAX_INT_DIGITS` digits, no number beyond a float, no nesting deeper
than `MAX_DEPTH`; a number checked to be finite and within a stated range. Each refusal is
the caller's error class with one line naming the input, what is wrong and what to do.
"""

from __future__ import annotations

import json
import math
import os

MAX_INT_DIGITS = 20  # a seed or a count; beyond it no field of ours is an integer
MAX_DEPTH = 64  # our documents nest a few levels; a parser's recursion is not a bound


class _Refused(ValueError):
    """Raised inside the JSON parser's hooks; turned into the caller's error."""


def _int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _Refused(f"an integer of {len(text.lstrip('-'))} digits")
    return int(text)


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"the number {text[:24]} is beyond a float")
    return value


def _constant(text: str):
    raise _Refused(f"{text} is not a JSON number (write null)")


def _depth(text: str) -> int:
    """The deepest nesting of ``text``'s arrays and objects (brackets inside strings
    skipped)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def parse_json(text: str, where: str, error: type[Exception], fix: str):
    """The JSON value of ``text``, bounded as the module says.

    Raises:
        error: ``"<where>: not readable JSON (<why>); <fix>"``.
    """
    try:
        if "[" in text or "{" in text:
            if text.count("[") + text.count("{") > MAX_DEPTH and _depth(text) > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels")
        return json.loads(text, parse_int=_int, parse_float=_float, parse_constant=_constant)
    except (_Refused, json.JSONDecodeError, RecursionError) as exc:
        raise error(f"{where}: not readable JSON ({exc}); {fix}") from None


def load_json(path: str | os.PathLike[str], max_bytes: int, error: type[Exception], fix: str):
    """The JSON value of a small regular file (see `catchmap.files.read_regular`).

    Raises:
        error: one line for a missing, unreadable, oversized or non-regular file, text
            that is not UTF-8 or not JSON, or a value outside the bounds above.
    """
    from catchmap.files import read_regular

    try:
        data = read_regular(path, max_bytes, error)
    except FileNotFoundError:
        raise error(f"{path}: no such file; check the path") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder; pass a file") from None
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror or exc}); check the path") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{path}: not UTF-8 text; {fix}") from None
    return parse_json(text, str(path), error, fix)


def shown(value) -> str:
    """A JSON value as a file writes it, with its kind, short: ``"pi/2" (a string)``."""
    kinds = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}
    kinds |= {list: "a list", dict: "an object", type(None): "null"}
    if isinstance(value, list | dict):
        text = "…"
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**MAX_INT_DIGITS:
        text = f"an integer of {len(str(abs(value)))} digits"
    else:
        text = json.dumps(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{text} ({kinds.get(type(value), type(value).__name__)})"


def number(value, where: str, low: float, high: float, error: type[Exception], fix: str) -> float:
    """A JSON number (int or float, not bool), finite and in [low, high], as a float."""
    ok = False
    if not isinstance(value, bool) and isinstance(value, int | float):
        try:
            ok = math.isfinite(float(value)) and low <= value <= high
        except OverflowError:
            ok = False
    if not ok:
        raise error(
            f"{where} must be a finite number in [{low:g}, {high:g}], got {shown(value)}; {fix}"
        )
    return float(value)


def integer(value, where: str, low: int, high: int, error: type[Exception], fix: str) -> int:
    """A JSON integer (not bool, not float) in [low, high]."""
    if type(value) is not int or not low <= value <= high:
        raise error(f"{where} must be an integer in [{low}, {high}], got {shown(value)}; {fix}")
    return value


def parse_float(text: str, where: str, low: float, high: float, error: type[Exception], fix: str):
    """A number written as text (a CSV or TSV cell), finite and in [low, high]."""
    try:
        value = float(text)
    except (ValueError, OverflowError):
        raise error(f"{where}: {text[:40]!r} is not a number; {fix}") from None
    if not (math.isfinite(value) and low <= value <= high):
        raise error(f"{where}: {text[:40]!r} is not a finite number in [{low:g}, {high:g}]; {fix}")
    return value
