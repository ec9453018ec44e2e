"""One output-path policy for every command (catchmap.files), and the cases fuzzing found
(issue 27: D1-D5, H2, H4, W6, C12, C13): refused in one line before any work, or written
correctly; nothing a command did not name as its output changes."""

import json
import os
import signal
import stat
import time
from pathlib import Path

import pytest

from catchmap.errors import CatchmapError
from catchmap.files import (
    MARKER,
    check_folder,
    claimed_folder,
    marked_kind,
    replaced_folder,
    write_atomic,
)
from hostile import changed, one_line_refusal, run_command, run_in_process, snapshot


def test_a_symlink_is_written_through_and_stays_a_link(tmp_path):
    (tmp_path / "real.txt").write_text("old")
    os.chmod(tmp_path / "real.txt", 0o640)
    (tmp_path / "link.txt").symlink_to("real.txt")
    write_atomic(tmp_path / "link.txt", "new")
    assert (tmp_path / "link.txt").is_symlink() and os.readlink(tmp_path / "link.txt") == "real.txt"
    assert (tmp_path / "real.txt").read_text() == "new"
    assert stat.S_IMODE((tmp_path / "real.txt").stat().st_mode) == 0o640, "its mode kept"
    (tmp_path / "dangling.txt").symlink_to("made.txt")
    write_atomic(tmp_path / "dangling.txt", "x")
    assert (tmp_path / "made.txt").read_text() == "x" and (tmp_path / "dangling.txt").is_symlink()


@pytest.mark.parametrize("kind", ["fifo", "device", "folder", "loop", "missing-folder"])
def test_what_is_not_a_regular_file_is_refused_and_left_alone(tmp_path, kind):
    path = tmp_path / "out.json"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        path.symlink_to("/dev/null")
    elif kind == "folder":
        path.mkdir()
    elif kind == "loop":
        path.symlink_to(path)
    else:
        path = tmp_path / "nope" / "out.json"
    before = snapshot(tmp_path)
    with pytest.raises(CatchmapError) as exc:
        write_atomic(path, "x")
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)
    assert snapshot(tmp_path) == before


def test_the_cli_writes_through_symlinks_d1(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("scene-real.xml").write_text("old")
    Path("link.xml").symlink_to("scene-real.xml")
    status, _, _ = run_in_process(["scene", "--out", "link.xml"], capsys)
    assert status == 0 and Path("link.xml").is_symlink()
    assert Path("scene-real.xml").read_text().startswith("<mujoco")
    Path("link.json").symlink_to("results.json")
    argv = ["eval", "--n", "1", "--vision", "ideal", "--json", "link.json"]
    assert run_in_process(argv, capsys)[0] == 0
    assert Path("link.json").is_symlink() and json.loads(Path("results.json").read_text())["n"] == 1
    # /dev/stdout is a link to a pipe, a terminal or (under pytest) a deleted file: refused,
    # and never replaced by a file.
    status, _, err = run_in_process(["eval", "--n", "1", "--json", "/dev/stdout"], capsys)
    assert status == 1 and "--json /dev/stdout" in one_line_refusal(err, "eval")
    assert Path("/dev/stdout").is_symlink()
    result = run_command(["eval", "--n", "1", "--json", "/dev/stdout"])
    assert "leads into /proc" in one_line_refusal(result.stderr, "eval")
    assert result.returncode == 1


def test_json_dash_is_standard_output_alone_w6(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, out, err = run_in_process(
        ["eval", "--n", "1", "--vision", "ideal", "--json", "-"], capsys
    )
    assert status == 0 and json.loads(out)["n"] == 1, "stdout holds the JSON alone"
    assert "controller direct" in err, "the table went to standard error"
    assert list(tmp_path.iterdir()) == [], "no file named '-', no stream"
    status, out, _ = run_in_process(["scene", "--out", "-"], capsys)
    assert status == 0 and out.startswith("<mujoco") and list(tmp_path.iterdir()) == []
    status, _, err = run_in_process(["eval", "--n", "1", "--jsonl", "-"], capsys)
    assert status == 1 and "--jsonl -" in one_line_refusal(err, "eval")


def _user_folder(tmp_path: Path, *names: str) -> Path:
    folder = tmp_path / "mine"
    folder.mkdir()
    for name in names:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(f"the user's {name}")
    return folder


@pytest.mark.parametrize(
    "argv",
    [
        ["demo", "--out", "{D}"],  # D3
        ["figure2", "--out", "{D}"],
        ["compare", "--n", "1", "--out", "{D}"],
        ["compare", "--families", "paper,lob", "--n", "1", "--out", "{D}"],
        ["report", "{R}", "--out", "{D}"],  # D4: names catchmap's own, not written by it
        ["eval", "--n", "1", "--report", "{D}"],  # D5: before the campaign
        ["compare", "--n", "1", "--report", "{D}"],
        ["eval", "--n", "1", "--trace", "{D}"],
        ["throws", "--n", "1", "--out", "{D}"],
        ["mocap", "{R}", "--out", "{D}"],
    ],
)
def test_a_folder_catchmap_did_not_write_is_refused_before_any_work(
    argv, tmp_path, capsys, monkeypatch
):
    import catchmap.evaluation.campaign as campaign
    import catchmap.evaluation.episode as episode

    def no_work(*args, **kwargs):
        raise AssertionError("work started before the output folder was checked")

    monkeypatch.setattr(campaign, "evaluate_many", no_work)
    monkeypatch.setattr(episode, "run_throw", no_work)
    folder = _user_folder(tmp_path, "record.json", "index.html", "assets/a.svg", "table.txt")
    results = tmp_path / "results.json"
    results.write_text("{}")
    before = snapshot(tmp_path)
    argv = [a.format(D=folder, R=results) for a in argv]
    status, _, err = run_in_process(argv, capsys)
    assert status == 1
    assert "which catchmap did not write" in one_line_refusal(err, argv[0])
    assert changed(before, snapshot(tmp_path)) == []


def test_trace_into_the_throws_read_is_refused_d2(tmp_path, capsys):
    from catchmap.ball.scenarios import generate_throws
    from catchmap.ball.throw_file import write_throw

    throws = tmp_path / "recordings"
    assert run_in_process(["throws", "--n", "1", "--out", str(throws)], capsys)[0] == 0
    (user,) = generate_throws(1, seed=3)
    write_throw(tmp_path / "flight.csv", user)
    before = snapshot(tmp_path)
    for source, trace in ((throws, throws), (tmp_path / "flight.csv", tmp_path)):
        argv = ["eval", "--throws", str(source), "--trace", str(trace), "--vision", "ideal"]
        status, _, err = run_in_process(argv, capsys)
        assert status == 1 and "--trace" in one_line_refusal(err, "eval")
    assert snapshot(tmp_path) == before


def test_a_fifo_stream_is_refused_not_waited_on_h2(tmp_path):
    os.mkfifo(tmp_path / "stream.jsonl")
    result = run_command(
        ["eval", "--n", "1", "--vision", "ideal", "--jsonl", str(tmp_path / "stream.jsonl")],
        timeout_s=60,
    )
    assert result.returncode == 1
    assert "is a FIFO" in one_line_refusal(result.stderr, "eval")


@pytest.mark.parametrize(
    "argv, says",
    [
        (["eval", "--n", "99999999999999999999"], "--n must be in"),  # H4
        (["compare", "--n", "2000000"], "--n must be in"),
        (["throws", "--n", "99999999999", "--out", "t"], "--n must be in"),
        (["eval", "--throws", ""], "empty path"),  # W6
        (["eval", "--json", ""], "empty path"),
    ],
)
def test_bounds_and_meaningless_paths_are_refused_in_one_line(
    argv, says, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    status, _, err = run_in_process(argv, capsys)
    assert status != 0 and says in one_line_refusal(err, argv[0])
    assert list(tmp_path.iterdir()) == []


def test_seed_with_throws_is_refused_w6(tmp_path, capsys):
    assert run_in_process(["throws", "--n", "1", "--out", str(tmp_path / "t")], capsys)[0] == 0
    status, _, err = run_in_process(
        ["eval", "--throws", str(tmp_path / "t"), "--seed", "3"], capsys
    )
    assert status == 1 and "--seed is for generated throws" in one_line_refusal(err, "eval")


def test_a_read_only_folder_is_not_replaced_w6(tmp_path, capsys):
    out = tmp_path / "t"
    assert run_in_process(["throws", "--n", "1", "--out", str(out)], capsys)[0] == 0
    os.chmod(out, 0o555)
    try:
        before = snapshot(tmp_path)
        status, _, err = run_in_process(["throws", "--n", "2", "--out", str(out)], capsys)
        assert status == 1 and "read-only" in one_line_refusal(err, "throws")
        assert snapshot(tmp_path) == before
    finally:
        os.chmod(out, 0o755)


def test_a_replaced_folder_holds_only_the_new_run_and_never_a_users_file(tmp_path):
    out = tmp_path / "out"
    with replaced_folder(out, "notes") as new:
        (new / "a.txt").write_text("1")
        (new / "b.txt").write_text("1")
    with replaced_folder(out, "notes") as new:
        (new / "a.txt").write_text("2")
    assert {p.name: p.read_text() for p in out.iterdir() if p.name != MARKER} == {"a.txt": "2"}
    assert marked_kind(out) == "notes"
    assert [p.name for p in tmp_path.iterdir()] == ["out"], "no hidden folder left"
    (out / "mine.md").write_text("the user's")
    with pytest.raises(CatchmapError, match=r"holds mine\.md, which catchmap did not write"):
        check_folder(out, "notes")
    with pytest.raises(CatchmapError, match="holds catchmap's notes output, not report output"):
        check_folder(out, "report")
    (out / MARKER).write_text('{"written_by": "catchmap", "kind": "notes", "entries": [1]}')
    with pytest.raises(CatchmapError, match=f"holds a.txt, .* marks the folders .* {MARKER}"):
        check_folder(out, "notes")


def test_a_failed_or_interrupted_run_leaves_the_old_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    with replaced_folder(out, "notes") as new:
        (new / "a.txt").write_text("old")
    before = snapshot(tmp_path)
    for exc in (RuntimeError("failed"), KeyboardInterrupt()):
        with pytest.raises(type(exc)), replaced_folder(out, "notes") as new:
            (new / "a.txt").write_text("half")
            raise exc
        assert snapshot(tmp_path) == before
    with pytest.raises(RuntimeError), replaced_folder(tmp_path / "a" / "b" / "c", "notes"):
        raise RuntimeError("interrupted")
    assert snapshot(tmp_path) == before, "no parent folder left either"


def test_a_claimed_folder_is_filled_in_place_and_keeps_what_it_holds(tmp_path, monkeypatch):
    out = claimed_folder(tmp_path / "out", "compare")
    (out / "direct.jsonl").write_text("kept")
    (out / "mine.md").write_text("the user's")
    assert claimed_folder(tmp_path / "out", "compare") == out
    assert (out / "mine.md").read_text() == "the user's" and (out / "direct.jsonl").exists()
    (tmp_path / "file").write_text("x")
    with pytest.raises(CatchmapError, match="is a file; pass a folder"):
        check_folder(tmp_path / "file", "compare")
    monkeypatch.chdir(out)
    for folder in (".", "..", str(out)):
        with pytest.raises(CatchmapError, match="holds the current folder"):
            check_folder(folder, "compare")


def test_ctrl_c_in_demo_leaves_nothing_half_written_c12(tmp_path, capsys, monkeypatch):
    import catchmap.evaluation.episode as episode

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(episode, "run_throw", interrupted)
    status, _, err = run_in_process(["demo", "--out", str(tmp_path / "d")], capsys)
    assert status == 130 and "interrupted" in one_line_refusal(err, "demo")
    assert list(tmp_path.iterdir()) == []


def test_sigterm_ends_a_command_in_one_line_with_nothing_half_written_c12(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "d"
    child = subprocess.Popen(
        [sys.executable, "-m", "catchmap", "demo", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not any(tmp_path.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.05)  # the demo's hidden folder exists: it is at work
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 130
    assert "interrupted" in one_line_refusal(err, "demo")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "env, says",
    [
        ({"CATCHMAP_CACHE": "/proc/nope"}, "CATCHMAP_CACHE=/proc/nope"),
        ({"MUJOCO_GL": "bogus"}, "MUJOCO_GL"),
    ],
)
def test_an_environment_catchmap_cannot_run_in_is_one_line_c13(env, says, tmp_path):
    result = run_command(["scene", "--out", str(tmp_path / "s.xml")], env=env)
    assert result.returncode == 1 and says in one_line_refusal(result.stderr, "scene")
    assert list(tmp_path.iterdir()) == []


def test_resume_after_a_throw_file_changed_is_refused_w2(tmp_path, capsys):
    throws, stream = tmp_path / "t", tmp_path / "s.jsonl"
    assert run_in_process(["throws", "--n", "1", "--out", str(throws)], capsys)[0] == 0
    argv = ["eval", "--throws", str(throws), "--vision", "ideal", "--jsonl", str(stream)]
    assert run_in_process(argv, capsys)[0] == 0
    (csv,) = throws.glob("*.csv")
    lines = csv.read_text().splitlines()
    last = lines[-1].split(",")
    last[1] = repr(float(last[1]) + 0.01)  # one sample moved by 1 cm
    csv.write_text("\n".join([*lines[:-1], ",".join(last)]) + "\n")
    before = snapshot(tmp_path)
    status, _, err = run_in_process([*argv, "--resume"], capsys)
    assert status == 1 and "another campaign (throws_sha256" in one_line_refusal(err, "eval")
    assert snapshot(tmp_path) == before


def test_a_file_added_while_a_folder_is_replaced_is_never_removed(tmp_path):
    out = tmp_path / "out"
    with replaced_folder(out, "notes") as new:
        (new / "a.txt").write_text("1")
    with (
        pytest.raises(CatchmapError, match=r"holds mine\.txt"),
        replaced_folder(out, "notes") as new,
    ):
        (new / "a.txt").write_text("2")
        (out / "mine.txt").write_text("the user's, added meanwhile")
    assert (out / "mine.txt").read_text() == "the user's, added meanwhile"
    assert (out / "a.txt").read_text() == "1", "the old folder left as it was"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_users_file_deep_inside_a_replaced_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "site"
    with replaced_folder(out, "report") as new:
        (new / "assets").mkdir()
        (new / "assets" / "a.svg").write_text("ours")
    (out / "assets" / "mine.txt").write_text("the user's")
    with pytest.raises(CatchmapError, match=r"holds assets/mine\.txt, which catchmap did not"):
        check_folder(out, "report")
    (out / "assets" / "mine.txt").unlink()
    check_folder(out, "report")
    # A report inside a demo's folder answers for its own insides, by its own marker.
    demo = tmp_path / "demo"
    with replaced_folder(demo, "demo") as new, replaced_folder(new / "report", "report") as rep:
        (rep / "index.html").write_text("ours")
    with replaced_folder(demo / "report", "report") as rep:
        (rep / "index.html").write_text("ours again")
        (rep / "assets").mkdir()
    check_folder(demo, "demo")
    (demo / "report" / "notes.txt").write_text("the user's")
    with pytest.raises(CatchmapError, match=r"holds notes\.txt, which catchmap did not write"):
        check_folder(demo, "demo")


@pytest.mark.parametrize(
    "argv",
    [
        ["eval", "--n", "1", "--json", "{D}/r.json", "--report", "{D}"],
        ["eval", "--n", "1", "--trace", "{D}", "--report", "{D}"],
        ["eval", "--n", "1", "--jsonl", "{D}/s.jsonl", "--report", "{D}"],
        ["compare", "--n", "1", "--out", "{D}", "--report", "{D}"],
        ["compare", "--n", "1", "--out", "{D}/cmp", "--report", "{D}"],
    ],
)
def test_outputs_of_one_command_that_overlap_are_refused_before_any_work(
    argv, tmp_path, capsys, monkeypatch
):
    import catchmap.evaluation.campaign as campaign

    def no_work(*args, **kwargs):
        raise AssertionError("work started before the outputs were checked")

    monkeypatch.setattr(campaign, "evaluate_many", no_work)
    (tmp_path / "R").mkdir()
    argv = [a.format(D=tmp_path / "R") for a in argv]
    status, _, err = run_in_process(argv, capsys)
    assert status == 1 and "give them apart" in one_line_refusal(err, argv[0])
    assert list(tmp_path.iterdir()) == [tmp_path / "R"] and not any((tmp_path / "R").iterdir())


def test_a_folder_replaced_in_a_read_only_parent_is_refused_and_keeps_its_mode(tmp_path):
    parent = tmp_path / "ro"
    with replaced_folder(parent / "site", "report") as new:
        (new / "index.html").write_text("ours")
    os.chmod(parent / "site", 0o700)
    with replaced_folder(parent / "site", "report") as new:
        (new / "index.html").write_text("again")
    assert stat.S_IMODE((parent / "site").stat().st_mode) == 0o700, "its permissions kept"
    os.chmod(parent, 0o555)
    try:
        with pytest.raises(CatchmapError, match="read-only"):
            check_folder(parent / "site", "report")
    finally:
        os.chmod(parent, 0o755)


def test_dev_stdout_redirected_to_a_file_is_refused_not_replaced(tmp_path):
    import subprocess
    import sys

    with open(tmp_path / "out.txt", "w") as f:
        result = subprocess.run(
            [sys.executable, "-m", "catchmap", "eval", "--n", "1", "--json", "/dev/stdout"],
            stdout=f,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
        )
    assert result.returncode == 1
    assert "leads into /proc" in one_line_refusal(result.stderr, "eval")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_a_refusal_is_one_line_whatever_the_path_holds(tmp_path, capsys):
    (tmp_path / "x").write_text("a file where a folder is meant")
    for odd in ("a\rb", "a\u2028b", "a\nb", "a" * 300):
        status, _, err = run_in_process(
            ["eval", "--n", "1", "--json", f"{tmp_path}/{odd}/x"], capsys
        )
        assert status == 1
        one_line_refusal(err, "eval")
        status, _, err = run_in_process(["demo", "--out", f"{tmp_path}/x/{odd}/y"], capsys)
        assert status == 1
        one_line_refusal(err, "demo")
    assert [p.name for p in tmp_path.iterdir()] == ["x"]


def test_json_dash_to_a_closed_standard_output_is_refused_before_any_work(tmp_path):
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "catchmap", "scene", "--out", "-"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        timeout=60,
        preexec_fn=lambda: os.close(1),
    )
    assert result.returncode == 1
    assert "standard output is closed" in one_line_refusal(result.stderr, "scene")


def test_a_study_report_inside_its_out_is_refused_and_dev_shm_is_a_place(tmp_path, capsys):
    argv = ["compare", "--families", "paper,lob", "--n", "1", "--out", str(tmp_path / "F")]
    status, _, err = run_in_process([*argv, "--report", str(tmp_path / "F" / "paper")], capsys)
    assert status == 1 and "holds a folder per point" in one_line_refusal(err, "compare")
    assert list(tmp_path.iterdir()) == []
    if Path("/dev/shm").is_dir() and os.access("/dev/shm", os.W_OK):
        from catchmap.files import file_target

        target = Path("/dev/shm") / f"catchmap-test-{os.getpid()}.json"
        assert file_target(target) == target  # a folder in /dev is a folder like another


def test_a_marker_listing_many_entries_is_still_read(tmp_path):
    out = tmp_path / "big"
    with replaced_folder(out, "throws") as new:
        for k in range(60_000):  # a marker of over 1 MiB
            (new / f"seed0-{k:06d}.csv").touch()
    assert (out / MARKER).stat().st_size > 2**20
    assert check_folder(out, "throws") == out.resolve()


def test_an_interruption_an_extension_swallowed_still_commits_nothing_c12(
    tmp_path, capsys, monkeypatch
):
    """CasADi's SWIG wrappers swallow a KeyboardInterrupt raised while they read a Python
    property (seen: SIGTERM at 0.5 s into a demo ended it with status 0); the latch keeps
    the command from committing anything after the signal."""
    import catchmap.evaluation.episode as episode

    run_throw = episode.run_throw

    def swallowed(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # the handler runs here, and its exception is lost
        except KeyboardInterrupt:
            pass
        return run_throw(*args, **kwargs)

    monkeypatch.setattr(episode, "run_throw", swallowed)
    status, _, err = run_in_process(
        ["demo", "--vision", "ideal", "--out", str(tmp_path / "d")], capsys
    )
    assert status == 130 and "interrupted" in one_line_refusal(err, "demo")
    assert list(tmp_path.iterdir()) == []
    write_atomic(tmp_path / "after.txt", "a library call after the command is not refused")
