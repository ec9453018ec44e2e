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
from catchmap.ball.throw_file import read_throws, write_throw, written_by_catchmap
from catchmap.errors import CatchmapError, MappingFileError
from catchmap.files import check_replaceable, read_regular, replaced_folder
from catchmap.mapping.learned import default_mapping_path, load_default_mapping, load_mapping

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
            r"spec.q_alpha must be a finite number .*got NaN \(a number\)",
        ),
        (changed(q_alpha=100.0), r"spec.q_alpha must be .*got 100.0 \(a number\)"),
        (changed(q_alpha=True), r"spec.q_alpha must be .*got true \(a boolean\)"),
        (
            changed(scale=[float("nan"), 0.6, 6.6]),
            r"spec.scale\[0\] must be a finite number in \[0.001, 1000\], got NaN",
        ),
        (changed(scale=[0.4, 0.0, 6.6]), r"spec.scale\[1\] must be .*got 0.0"),
        (changed(scale=[0.4, 0.6]), r"spec.scale must be a list of 3, got … \(a list\)"),
        (changed(center=[0.0, "0.7", 0.0]), r'spec.center\[1\] must be .*got "0.7" \(a string\)'),
        (
            changed(q_nominal=[0.0, 0.0, float("inf"), 0.0]),
            r"spec.q_nominal\[2\] must be .*got Infinity",
        ),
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
        (with_speeds([8.0, float("nan")]), r"start_speed_mps must be .*got … \(a list\)"),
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
    with pytest.raises(MappingFileError, match="nested too deeply"):
        load_mapping(deep)
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    with pytest.raises(MappingFileError, match=r"pipe.json: is not a regular file \(a FIFO\)"):
        load_mapping(fifo)
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"format": "\xe9"}')
    with pytest.raises(MappingFileError, match="not a readable mapping file"):
        load_mapping(latin)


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


def _ours(path: Path) -> bool:
    return path.suffix == ".txt"


def test_a_replaced_folder_holds_only_the_new_run(tmp_path):
    out = tmp_path / "out"
    with replaced_folder(out, _ours) as new:
        (new / "a.txt").write_text("1")
        (new / "b.txt").write_text("1")
    with replaced_folder(out, _ours) as new:
        (new / "a.txt").write_text("2")
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "2"}
    assert [p.name for p in tmp_path.iterdir()] == ["out"], "no hidden folder left"


def test_a_failed_run_leaves_the_old_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    with pytest.raises(RuntimeError), replaced_folder(out, _ours) as new:
        (new / "a.txt").write_text("half")
        raise RuntimeError("interrupted")
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.txt": "old"}
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    with pytest.raises(RuntimeError), replaced_folder(tmp_path / "a" / "b" / "c", _ours):
        raise RuntimeError("interrupted")
    assert [p.name for p in tmp_path.iterdir()] == ["out"], "no parent folder left either"


def test_a_folder_with_foreign_files_or_above_the_cwd_is_refused(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.md").write_text("mine")
    with pytest.raises(CatchmapError, match=r"holds keep\.md, which catchmap did not write"):
        check_replaceable(out, _ours)
    (tmp_path / "file").write_text("x")
    with pytest.raises(CatchmapError, match="is a file; pass a folder"):
        check_replaceable(tmp_path / "file", _ours)
    monkeypatch.chdir(out)
    for folder in (".", "..", str(out)):
        with pytest.raises(CatchmapError, match="holds the current folder"):
            check_replaceable(folder, _ours)


def test_throws_command_replaces_its_earlier_run_and_keeps_foreign_folders(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["throws", "--n", "3", "--seed", "5", "--out", str(out)]) == 0
    assert main(["throws", "--n", "2", "--seed", "6", "--out", str(out)]) == 0
    assert [t.name for t in read_throws(out)] == ["seed6-0000", "seed6-0001"]
    assert all(written_by_catchmap(p) for p in out.iterdir())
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
