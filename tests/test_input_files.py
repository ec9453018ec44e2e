"""Input files that cannot break catchmap: mapping files checked field by field, files read
only when regular and small enough, output folders replaced whole or not at all."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from catchmap.__main__ import main
from catchmap.arm.robot import Robot
from catchmap.ball.throw_file import read_throws, write_throw
from catchmap.errors import CatchmapError, MappingFileError
from catchmap.files import MARKER, read_regular
from catchmap.mapping.learned import default_mapping_path, load_default_mapping, load_mapping
from hostile import changed as changed_entries
from hostile import one_line_refusal, run_in_process, snapshot

SHIPPED = default_mapping_path("highspeed")


def shipped_doc() -> dict:
    return json.loads(SHIPPED.read_text(encoding="utf-8"))


def changed(**spec) -> dict:
    """The shipped mapping's document with some ``spec`` fields replaced."""
    doc = shipped_doc()
    doc["spec"].update(spec)
    return doc


def with_alpha(factor: float) -> dict:
    doc = shipped_doc()
    doc["alpha"] = (np.array(doc["alpha"]) * factor).tolist()
    return doc


def with_top(**fields) -> dict:
    doc = shipped_doc()
    doc.update(fields)
    return doc


def without(key: str, in_spec: bool = False) -> dict:
    doc = shipped_doc()
    (doc["spec"] if in_spec else doc).pop(key)
    return doc


def with_speeds(value) -> dict:
    doc = shipped_doc()
    doc["meta"]["training"]["start_speed_mps"] = value
    return doc


ANGLE = r"\[-6.28319, 6.28319\]"


@pytest.mark.parametrize(
    ("doc", "pattern"),
    [
        (
            changed(q_alpha="pi/2"),
            rf'spec.q_alpha must be a finite number in {ANGLE}, got "pi/2" \(a string\)',
        ),
        (
            changed(q_alpha=float("nan")),
            r"not readable JSON \(NaN is not a JSON number \(write null\)\); write it with",
        ),
        (changed(q_alpha=100.0), r"spec.q_alpha must be .*got 100.0 \(a number\)"),
        (changed(q_alpha=True), r"spec.q_alpha must be .*got true \(a boolean\)"),
        (changed(scale=[float("nan"), 0.6, 6.6]), r"not readable JSON \(NaN is not a JSON"),
        (
            changed(scale=[1e-9, 0.6, 6.6]),
            r"spec.scale\[0\] must be a finite number in \[0.001, 1000\], got 1e-09",
        ),
        (changed(scale=[0.4, 0.0, 6.6]), r"spec.scale\[1\] must be .*got 0.0"),
        (changed(scale=[0.4, 0.6]), r"spec.scale must be a list of 3, got … \(a list\)"),
        (changed(center=[0.0, "0.7", 0.0]), r'spec.center\[1\] must be .*got "0.7" \(a string\)'),
        (
            changed(q_nominal=[0.0, 0.0, float("inf"), 0.0]),
            r"not readable JSON \(Infinity is not a JSON number",
        ),
        (changed(q_nominal=[0.0, 0.0, 7.0, 0.0]), r"spec.q_nominal\[2\] must be .*got 7.0"),
        (changed(q_nominal=[0.0, 0.0]), r"spec.q_nominal must be a list of 3 to 12 joint angles"),
        (changed(degree=1000), r"spec.degree must be an integer in \[2, 12\], got 1000"),
        (changed(degree=4.0), r"spec.degree must be an integer .*got 4.0 \(a number\)"),
        (changed(degree=True), r"spec.degree must be an integer .*got true \(a boolean\)"),
        (changed(elbow=7), r"spec.elbow must be an integer in \[0, 3\], got 7"),
        (changed(mapped=[0, 1, 1.5]), r"spec.mapped\[2\] must be an integer .*got 1.5"),
        (changed(mapped=[0, 1, 2]), r"spec: the elbow joint must be one of the mapped joints"),
        (changed(extra=1), r"spec must be an object with the fields elbow, q_alpha, .*'extra'"),
        (without("degree", in_spec=True), r"spec must be an object with the fields"),
        (with_alpha(1e300), r"alpha\[0\]\[0\] must be a finite number in \[-1e\+06, 1e\+06\]"),
        (with_alpha(1e6), r"alpha\[0\]\[1\] must be a finite number in \[-1e\+06, 1e\+06\]"),
        (with_top(alpha=[[1.0] * 4] * 3), r"alpha must be a finite 10x4 array .*got 3 rows"),
        (with_top(alpha=[["1.0"] * 4] * 10), r'alpha\[0\]\[0\] must be .*got "1.0" \(a string\)'),
        (with_top(alpha=[[1.0] * 3] * 10), r"alpha\[0\] must be a list of 4"),
        (
            with_top(version=True),
            r"version true \(a boolean\) is not this catchmap's \(the integer 1\)",
        ),
        (
            with_top(version=1.0),
            r"version 1.0 \(a number\) is not this catchmap's \(the integer 1\)",
        ),
        (with_top(version="1"), r'version "1" \(a string\) is not'),
        (without("version"), r"version null \(null\) is not"),
        (with_top(profile=5), r"profile must be a name, got 5 \(an integer\)"),
        (with_top(urdf_sha256=""), r'urdf_sha256 must be a name, got "" \(a string\)'),
        (with_top(meta=[1]), r"meta must be an object, got … \(a list\)"),
        (with_speeds([9.0, 8.0]), r"meta.training.start_speed_mps must be \[low, high\] m/s"),
        (with_speeds([8.0, float("nan")]), r"not readable JSON \(NaN is not a JSON number"),
        (with_speeds([8.0, -1.0]), r"start_speed_mps must be .*got … \(a list\)"),
        (with_speeds("8-10"), r'start_speed_mps must be .*got "8-10" \(a string\)'),
        (with_speeds([8.0, True]), r"start_speed_mps must be \[low, high\]"),
        (with_top(comment="x"), r"unknown field 'comment'"),
        (without("alpha"), r"no field 'alpha'"),
    ],
)
def test_every_field_of_a_mapping_file_is_checked(tmp_path, doc, pattern):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(MappingFileError, match=pattern) as info:
        load_mapping(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message


def test_angles_the_arm_cannot_reach_are_refused_against_the_robot(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(changed(q_alpha=3.5)), encoding="utf-8")
    assert load_mapping(path).spec.q_alpha == 3.5, "a finite angle within ±2π reads"
    with pytest.raises(MappingFileError, match=r"spec.q_alpha = 3.5 rad is outside joint 4's"):
        load_mapping(path, Robot())
    path.write_text(json.dumps(changed(q_nominal=[0.0, 0.0, 6.0, 0.0])), encoding="utf-8")
    with pytest.raises(MappingFileError, match=r"spec.q_nominal\[2\] = 6 rad is outside"):
        load_mapping(path, Robot())


def test_a_bad_mapping_file_stops_eval_in_one_line(tmp_path, capsys):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(changed(q_alpha="pi/2")), encoding="utf-8")
    assert main(["eval", "--n", "1", "--vision", "ideal", "--mapping", str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert "spec.q_alpha must be a finite number" in err and "\n" not in err


def test_unreadable_mapping_files_are_refused_in_one_line(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000, encoding="utf-8")
    with pytest.raises(MappingFileError, match="nested deeper than 64 levels"):
        load_mapping(deep)
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    with pytest.raises(MappingFileError, match=r"pipe.json: is not a regular file \(a FIFO\)"):
        load_mapping(fifo)
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"format": "\xe9"}')
    with pytest.raises(MappingFileError, match=r"latin\.json: not UTF-8 text"):
        load_mapping(latin)


HUGE = int("9" * 400)


def with_huge_number_at(where: str) -> dict:
    """The shipped mapping with a 400-digit integer at ``where`` (a field of ``spec``,
    ``alpha`` or ``meta``)."""
    doc = shipped_doc()
    if where == "alpha":
        doc["alpha"][3][1] = HUGE
    elif where == "meta":
        doc["meta"]["training"]["start_speed_mps"] = [HUGE, HUGE]
    else:
        doc["spec"][where] = HUGE
    return doc


@pytest.mark.parametrize("where", ["q_alpha", "degree", "elbow", "alpha", "meta"])
def test_a_400_digit_integer_is_refused_in_one_line(tmp_path, where):
    """C5: a float() of it raised OverflowError in eval, compare and figure2."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(with_huge_number_at(where)), encoding="utf-8")
    with pytest.raises(MappingFileError) as info:
        load_mapping(path, Robot())
    assert str(info.value) == (
        f"{path}: not readable JSON (an integer of 400 digits); write it with `catchmap learn`"
    )


@pytest.mark.parametrize(
    ("spec", "pattern"),
    [
        # Joints 1 and 3 of the WAM are in line while joint 2 stays at 0: J_c is singular.
        (
            {"mapped": [0, 2, 3]},
            r"spec.mapped \[0, 2, 3\] \(joints 1, 3, 4\) cannot move the catch point in "
            r"three directions on this arm .*; map joints such as the shipped mappings' "
            r"\[0, 1, 3\] and learn the mapping again",
        ),
        (
            {"mapped": [0, 1, 2], "elbow": 2},
            r"spec: the catch point must hang from the elbow's link; learn the mapping again",
        ),
    ],
)
def test_a_mapping_that_cannot_run_on_the_arm_is_refused_at_load(tmp_path, spec, pattern):
    """W3: it loaded, then every throw raised LinAlgError (C10: figure2 a traceback)."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(changed(**spec)), encoding="utf-8")
    assert load_mapping(path).spec.mapped == tuple(spec["mapped"]), "well formed as a file"
    with pytest.raises(MappingFileError, match=pattern) as info:
        load_mapping(path, Robot())
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)


@pytest.mark.parametrize("mapped", [[1, 2, 3], [3, 1, 0]])
def test_mapped_joints_that_can_run_still_load(tmp_path, mapped):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(changed(mapped=mapped)), encoding="utf-8")
    assert load_mapping(path, Robot()).spec.mapped == tuple(mapped)


def test_figure2_refuses_a_degenerate_mapping_in_one_line_and_writes_nothing(tmp_path, capsys):
    """C10."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(changed(mapped=[0, 2, 3])), encoding="utf-8")
    before = snapshot(tmp_path)
    argv = ["figure2", "--out", str(tmp_path / "fig"), "--mapping", str(path)]
    status, _, err = run_in_process(argv, capsys)
    assert status == 1
    assert "m.json: spec.mapped [0, 2, 3] (joints 1, 3, 4) cannot" in one_line_refusal(
        err, "figure2"
    )
    assert changed_entries(before, snapshot(tmp_path), outputs=("fig",)) == []


@pytest.mark.parametrize("command", ["eval", "compare", "figure2"])
def test_commands_refuse_a_400_digit_integer_in_one_line(tmp_path, capsys, command):
    """C5, through the command line: nothing but the named outputs is touched."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(with_huge_number_at("q_alpha")), encoding="utf-8")
    before = snapshot(tmp_path)
    argv = {
        "eval": ["eval", "--n", "1", "--vision", "ideal", "--json", str(tmp_path / "r.json")],
        "compare": ["compare", "--n", "1", "--vision", "ideal", "--out", str(tmp_path / "c")],
        "figure2": ["figure2", "--out", str(tmp_path / "c")],
    }[command]
    status, _, err = run_in_process([*argv, "--mapping", str(path)], capsys)
    assert status == 1
    assert "m.json: not readable JSON (an integer of 400 digits)" in one_line_refusal(err, command)
    assert changed_entries(before, snapshot(tmp_path), outputs=("r.json", "r.jsonl", "c")) == []


@pytest.mark.parametrize("profile", ["highspeed", "stock"])
def test_the_shipped_mappings_load_exactly_as_written(profile):
    robot = Robot(profile)
    learned = load_default_mapping(robot)
    doc = json.loads(default_mapping_path(profile).read_text(encoding="utf-8"))
    assert learned.alpha.tobytes() == np.array(doc["alpha"], dtype=float).tobytes()
    assert learned.spec.q_alpha == doc["spec"]["q_alpha"]
    assert learned.spec.scale == tuple(doc["spec"]["scale"])
    assert learned.profile == profile and learned.meta == doc["meta"]


def test_read_regular_reads_a_file_and_refuses_the_rest(tmp_path):
    path = tmp_path / "f.txt"
    path.write_bytes(b"12345")
    assert read_regular(path, 5, CatchmapError) == b"12345"
    with pytest.raises(CatchmapError, match=r"f.txt: is 0.0 MiB, more than the"):
        read_regular(path, 4, CatchmapError)
    with pytest.raises(IsADirectoryError):
        read_regular(tmp_path, 5, CatchmapError)
    with pytest.raises(FileNotFoundError):
        read_regular(tmp_path / "gone", 5, CatchmapError)
    (tmp_path / "tty").symlink_to("/dev/null")
    with pytest.raises(CatchmapError, match=r"tty: is not a regular file \(a character device\)"):
        read_regular(tmp_path / "tty", 5, CatchmapError)


def _files(folder: Path) -> dict[str, str]:
    """A folder's files and their text, catchmap's marker aside."""
    return {p.name: p.read_text() for p in folder.iterdir() if p.name != MARKER}


def test_throws_command_replaces_its_earlier_run_and_keeps_foreign_folders(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["throws", "--n", "3", "--seed", "5", "--out", str(out)]) == 0
    assert main(["throws", "--n", "2", "--seed", "6", "--out", str(out)]) == 0
    assert [t.name for t in read_throws(out)] == ["seed6-0000", "seed6-0001"]
    assert sorted(_files(out)) == ["seed6-0000.csv", "seed6-0001.csv"]
    (out / "README.md").write_text("my notes")
    before = sorted(p.name for p in out.iterdir())
    capsys.readouterr()
    assert main(["throws", "--n", "4", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert re.search(r"holds README.md, which catchmap did not write; pass a new", err)
    assert sorted(p.name for p in out.iterdir()) == before


def test_throws_command_writes_nothing_when_a_write_fails(tmp_path, monkeypatch):
    import catchmap.ball.throw_file as throw_file

    out = tmp_path / "t"
    calls = []

    def fail_on_second(path, throw, **kwargs):
        calls.append(path)
        if len(calls) == 2:
            raise CatchmapError("disk full")
        write_throw(path, throw, **kwargs)

    monkeypatch.setattr(throw_file, "write_throw", fail_on_second)
    assert main(["throws", "--n", "3", "--out", str(out)]) == 1
    assert len(calls) == 2
    assert not out.exists() and not list(tmp_path.iterdir())
