"""Malformed input files, generated (issue 27): throw CSVs, Qualisys TSVs and mapping JSONs,
each mutated from a valid one (hostile numbers and strings in its cells, rows and columns
dropped or repeated, huge exponents and integers, deep nesting, byte-order marks, NUL bytes,
CRLF, bytes that are not UTF-8, a cut end). The reader returns a result that holds what it
promises, or refuses the file with a `CatchmapError` of one line naming it; nothing else is
raised. Through the command line, the refusal is one line and only the named outputs change.
"""

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from catchmap.arm.robot import Robot
from catchmap.ball import mocap
from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw import Throw
from catchmap.ball.throw_file import (
    MAX_DURATION_S,
    MAX_EXTENT_M,
    MIN_SAMPLES,
    read_throw,
    read_throws,
    write_throw,
)
from catchmap.errors import CatchmapError
from catchmap.mapping.learned import MAX_ABS_ALPHA, default_mapping_path, load_mapping
from hostile import changed, one_line_refusal, run_in_process, snapshot

DATA = Path(__file__).parent / "data" / "mocap_one_throw.tsv"
SHIPPED = default_mapping_path("highspeed")

NUMBERS = (
    "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e308", "1e309", "-1e999", "1e-320",
    "1e300", "-1e300", "1e-300", "9" * 400, "-" + "9" * 400, "0x10", "1_000", "+1", "-0",
    "1.5e", "e5", ".", "1,5", "1.2.3", "\u0663", "\uff11\uff12", "1e+0400", "0" * 5000 + "1",
)  # fmt: skip
STRINGS = ("", " ", "abc", "\x00", "1\x00", "\ufeff1", "\t", "\r", "\u2028", "<script>", "'")


def hostile_cells():
    """Text a cell may hold: hostile numbers and strings, any float, any integer, any text,
    and numbers a file could hold (so that some mutated files are still read)."""
    hostile = st.one_of(
        st.sampled_from(NUMBERS + STRINGS),
        st.floats().map(repr),
        st.integers().map(str),
        st.text(max_size=12),
    )
    plausible = st.one_of(
        st.floats(-3.0, 3.0).map(repr), st.floats(-3000.0, 3000.0).map(lambda v: f"{v:.3f}")
    )
    return st.one_of(hostile, plausible)


def mutated_table(draw, lines: list[str], sep: str, first_row: int) -> list[str]:
    """``lines`` of ``sep``-separated cells with a few mutations at or after ``first_row``:
    a cell replaced, a row dropped or repeated, a column dropped or repeated."""
    lines = list(lines)
    for _ in range(draw(st.integers(0, 3))):
        if len(lines) <= first_row:
            break
        kind = draw(st.sampled_from(["cell"] * 3 + ["drop row", "repeat row", "column"]))
        r = draw(st.integers(first_row, len(lines) - 1))
        cells = lines[r].split(sep)
        if kind == "cell":
            cells[draw(st.integers(0, len(cells) - 1))] = draw(hostile_cells())
            lines[r] = sep.join(cells)
        elif kind == "drop row":
            del lines[r]
        elif kind == "repeat row":
            lines.insert(r, lines[r])
        else:
            c, repeat = draw(st.integers(0, len(cells) - 1)), draw(st.booleans())
            for k in range(first_row, len(lines)):
                row = lines[k].split(sep)
                if c < len(row):
                    row[c : c + 1] = [row[c]] * 2 if repeat else []
                lines[k] = sep.join(row)
    return lines


def encoded(draw, lines: list[str]) -> bytes:
    """The lines as bytes, perhaps with CRLF, a BOM, a NUL or a byte that is not UTF-8
    inserted, or cut short."""
    data = (draw(st.sampled_from(["\n", "\r\n", "\r"])).join(lines) + "\n").encode("utf-8")
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2]))):
        at = draw(st.integers(0, len(data)))
        kind = draw(st.sampled_from(["bom", "nul", "latin", "cut"]))
        if kind == "cut":
            data = data[:at]
        else:
            data = (
                data[:at]
                + {"bom": b"\xef\xbb\xbf", "nul": b"\x00", "latin": b"\xe9"}[kind]
                + data[at:]
            )
    return data


def assert_refused(exc: CatchmapError, path: Path) -> None:
    """A refusal: one line, naming the file (`--hypothesis-show-statistics` counts them)."""
    message = str(exc)
    assert len(message.splitlines()) == 1 and "\n" not in message and "\r" not in message
    assert str(path) in message, message
    event("refused")


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def _throw_lines(last: int | None = None) -> list[str]:
    """A generated throw's file, or the file of its ``last`` samples only (a ball first
    seen near the arm: a short simulation)."""
    throw = generate_throws(1, seed=4)[0]
    if last is not None:
        throw = Throw(throw.t_s[-last:], throw.p_world[-last:], p_aim=throw.p_aim)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.csv"
        write_throw(path, throw, comment="fuzzed")
        return path.read_text(encoding="utf-8").splitlines()


THROW_LINES, LATE_THROW_LINES = _throw_lines(), _throw_lines(last=60)


@st.composite
def throw_files(draw, source: list[str] = THROW_LINES) -> bytes:
    lines = list(source)
    header = lines.index("t,x,y,z")
    if draw(st.integers(0, 2)) == 0:
        aim = draw(st.lists(hostile_cells(), min_size=draw(st.sampled_from([3, 3, 0, 2, 4]))))
        lines.insert(draw(st.integers(0, header)), f"# aim: {' '.join(aim[:4])}")
        header += 1
    if draw(st.integers(0, 5)) == 0:
        lines[header] = ",".join(draw(st.lists(hostile_cells(), min_size=1, max_size=6)))
    return encoded(draw, mutated_table(draw, lines, ",", header + 1))


@given(data=throw_files())
def test_a_mutated_throw_file_reads_correctly_or_is_refused_in_one_line(folder, data):
    path = folder / "throw.csv"
    path.write_bytes(data)
    try:
        throw = read_throw(path)
    except CatchmapError as exc:
        assert_refused(exc, path)
        return
    event("read")
    t, p = throw.t_s, throw.p_world
    assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0.0)
    assert t[-1] - t[0] <= MAX_DURATION_S
    valid = ~np.isnan(p).any(axis=1)
    assert valid.sum() >= MIN_SAMPLES and np.all(np.isnan(p[~valid]))
    assert np.all(np.abs(p[valid]) <= MAX_EXTENT_M)
    if throw.p_aim is not None:
        assert np.all(np.abs(throw.p_aim) <= MAX_EXTENT_M)


MOCAP_LINES = DATA.read_text(encoding="utf-8").splitlines()
FRAME_LINE = next(i for i, line in enumerate(MOCAP_LINES) if line.startswith("Frame\t"))


@st.composite
def mocap_files(draw) -> bytes:
    lines = list(MOCAP_LINES)
    if draw(st.booleans()):
        k = draw(st.integers(0, FRAME_LINE))  # a header line (or the Frame line) changed
        key, _, value = lines[k].partition("\t")
        cells = value.split("\t")
        cells[draw(st.integers(0, len(cells) - 1))] = draw(hostile_cells())
        lines[k] = "\t".join([key, *cells])
    return encoded(draw, mutated_table(draw, lines, "\t", FRAME_LINE + 1))


@given(data=mocap_files())
def test_a_mutated_recording_reads_correctly_or_is_refused_in_one_line(folder, data):
    path = folder / "rec.tsv"
    path.write_bytes(data)
    try:
        rec = mocap.read_qualisys_tsv(path)
    except CatchmapError as exc:
        assert_refused(exc, path)
        return
    event("read")
    assert mocap.MIN_RATE_HZ <= rec.rate_hz <= mocap.MAX_RATE_HZ
    assert np.all(np.isfinite(rec.t_s)) and np.all(np.diff(rec.t_s) > 0.0)
    assert rec.points.ndim == 3 and rec.points.shape[::2] == (len(rec.t_s), 3)
    seen = ~np.isnan(rec.points).any(axis=2)
    assert np.all(np.isnan(rec.points[~seen]))
    assert np.all(np.abs(rec.points[seen]) <= MAX_EXTENT_M)
    for flight in mocap.flights_of(rec):  # linking and cutting raise nothing either
        assert np.all(np.diff(flight.t_s) > 0.0)


SHIPPED_DOC = json.loads(SHIPPED.read_text(encoding="utf-8"))


def json_values():
    scalars = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(),
        st.floats(),
        st.text(max_size=8),
        st.sampled_from([int("9" * 400), -(10**400), 10**20, 2**63, 1e308, -0.0, 5e-324]),
    )

    def containers(inner):
        return st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)

    return st.recursive(scalars, containers, max_leaves=6)


def paths_into(doc) -> list[tuple]:
    """Every path (keys and indexes) to a value inside ``doc``."""
    found = [()]
    items = (
        doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    )
    for key, value in items:
        found += [(key, *rest) for rest in paths_into(value)]
    return found


ALL_PATHS = paths_into(SHIPPED_DOC)


def _holds(parent, key) -> bool:
    if isinstance(parent, dict):
        return key in parent
    return isinstance(parent, list) and isinstance(key, int) and key < len(parent)


def replaced(doc, where: tuple, value, delete: bool = False) -> None:
    """``doc`` with the value at ``where`` replaced (or deleted), if it is still there."""
    for key in where[:-1]:
        if not _holds(doc, key):
            return
        doc = doc[key]
    if _holds(doc, where[-1]):
        if delete:
            del doc[where[-1]]
        else:
            doc[where[-1]] = value


@st.composite
def mapping_files(draw) -> bytes:
    doc = json.loads(json.dumps(SHIPPED_DOC))
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(ALL_PATHS[1:]))
        kind = draw(st.sampled_from(["value", "value", "value", "delete", "deep"]))
        value = "<deep>" if kind == "deep" else draw(json_values())
        replaced(doc, where, value, delete=kind == "delete")
    text = json.dumps(doc, indent=draw(st.sampled_from([None, 1])))
    depth = draw(st.integers(50, 100_000))
    text = text.replace('"<deep>"', "[" * depth + "0" + "]" * depth)
    return encoded(draw, text.splitlines())


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot()


@given(data=mapping_files())
def test_a_mutated_mapping_loads_correctly_or_is_refused_in_one_line(folder, robot, data):
    path = folder / "mapping.json"
    path.write_bytes(data)
    try:
        learned = load_mapping(path, robot)
    except CatchmapError as exc:
        assert_refused(exc, path)
        return
    event("read")
    spec = learned.spec
    assert learned.alpha.shape == (spec.n_basis, robot.nq)
    assert np.all(np.abs(learned.alpha) <= MAX_ABS_ALPHA)
    numbers = [spec.q_alpha, *spec.q_nominal, *spec.center, *spec.scale]
    assert all(math.isfinite(v) and abs(v) <= 1e3 for v in numbers)
    assert spec.elbow in spec.mapped and 2 <= spec.degree <= 12


# capsys is read (and so emptied) before each example's command.
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=throw_files(LATE_THROW_LINES), twin=st.booleans())
def test_eval_reads_a_mutated_throw_folder_or_refuses_it_in_one_line(folder, capsys, data, twin):
    """`eval --throws`: a result, or one line; the throws folder is never changed."""
    capsys.readouterr()
    throws, out = folder / "throws", folder / "out.json"
    throws.mkdir(exist_ok=True)
    for old in throws.iterdir():
        old.unlink()
    out.unlink(missing_ok=True)
    (throws / "a.csv").write_bytes(data)
    if twin:  # another file of the same throw name (W5)
        write_throw(throws / "A.CSV", generate_throws(1, seed=5)[0])
    before = snapshot(folder)
    argv = ["eval", "--throws", str(throws), "--vision", "ideal", "--workers", "1"]
    status, _, err = run_in_process([*argv, "--json", str(out)], capsys)
    if twin:
        assert status == 1
        assert "give one throw name ('a', ignoring case)" in one_line_refusal(err, "eval")
    elif status != 0:
        assert status == 1 and str(throws) in one_line_refusal(err, "eval")
    else:
        assert read_throws(throws) and json.loads(out.read_text())["n"] == 1
    assert changed(before, snapshot(folder), outputs=("out.json", "out.jsonl")) == []


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=mocap_files())
def test_mocap_command_cuts_a_mutated_recording_or_refuses_it_in_one_line(folder, capsys, data):
    capsys.readouterr()
    rec, out = folder / "rec.tsv", folder / "mocap-out"
    rec.write_bytes(data)
    before = snapshot(folder)
    status, _, err = run_in_process(["mocap", str(rec), "--out", str(out)], capsys)
    if status != 0:
        assert status == 1
        one_line_refusal(err, "mocap")
    assert changed(before, snapshot(folder), outputs=("mocap-out",)) == []
