"""Hostile output paths, generated (issue 27): whatever stands at the path a command
writes (nothing, a file, a symlink to a file or into nowhere, a loop, a FIFO, a device, a
folder of the user's or of catchmap's, read-only), the command writes its output correctly
or refuses in one line; no traceback, and nothing but the named output changes."""

import json
import os
import tempfile
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from catchmap.__main__ import main
from catchmap.files import MARKER
from hostile import changed, snapshot

PLACES = (
    "absent",
    "file",
    "read-only file",
    "link to file",
    "link to nothing",
    "link into a missing folder",
    "link loop",
    "fifo",
    "device",
    "empty folder",
    "user folder",
    "read-only folder",
    "catchmap folder, same kind",
    "catchmap folder, other kind",
    "catchmap folder with a user file",
    "bad marker",
    "link to user folder",
    "under a file",
)

# (command line with {P} for the output, what a written output is: a file or a folder of
# a kind).
COMMANDS = {
    "scene": (["scene", "--out", "{P}"], "file"),
    "throws": (["throws", "--n", "1", "--out", "{P}"], "throws"),
    "eval-json": (["eval", "--n", "1", "--vision", "ideal", "--json", "{P}"], "file"),
}


def _make(root: Path, place: str, kind: str) -> Path:
    """Something of ``place`` at ``root/out``; the path given to the command."""
    path = root / "out"
    if place == "file":
        path.write_text("the user's")
    elif place == "read-only file":
        path.write_text("the user's")
        path.chmod(0o444)
    elif place == "link to file":
        (root / "target").write_text("the user's")
        path.symlink_to("target")
    elif place == "link to nothing":
        path.symlink_to("target")
    elif place == "link into a missing folder":
        path.symlink_to("nowhere/target")
    elif place == "link loop":
        path.symlink_to("out")
    elif place == "fifo":
        os.mkfifo(path)
    elif place == "device":
        path.symlink_to("/dev/null")
    elif place == "under a file":
        (root / "blocker").write_text("the user's")
        return root / "blocker" / "out"
    elif place.startswith("link to user folder"):
        (root / "theirs").mkdir()
        (root / "theirs" / "keep.txt").write_text("the user's")
        path.symlink_to("theirs")
    elif place != "absent":
        path.mkdir()
        marker = {"written_by": "catchmap", "kind": kind, "entries": []}
        if place == "user folder":
            (path / "keep.txt").write_text("the user's")
        elif place == "read-only folder":
            (path / MARKER).write_text(json.dumps(marker))
            path.chmod(0o555)
        elif place.startswith("catchmap folder"):
            marker["kind"] = "other" if place.endswith("other kind") else kind
            (path / MARKER).write_text(json.dumps(marker))
            if place.endswith("user file"):
                (path / "keep.txt").write_text("the user's")
        elif place == "bad marker":
            (path / MARKER).write_text("{not json")
            (path / "keep.txt").write_text("the user's")
    return path


def _named(root: Path, path: Path) -> tuple[str, ...]:
    """What a command writing ``path`` may change, relative to ``root``: the path, and a
    symlink's target."""
    names = {os.path.relpath(path, root)}
    real = os.path.realpath(path)
    if real.startswith(str(root.resolve())):
        names.add(os.path.relpath(real, root.resolve()))
    return tuple(names)


@given(command=st.sampled_from(sorted(COMMANDS)), place=st.sampled_from(PLACES))
def test_any_output_path_is_written_correctly_or_refused_in_one_line(command, place):
    import io
    from contextlib import redirect_stderr, redirect_stdout

    argv, kind = COMMANDS[command]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        path = _make(root, place, kind)
        before = snapshot(root)
        out, err = io.StringIO(), io.StringIO()
        try:
            with redirect_stdout(out), redirect_stderr(err):
                try:
                    status = main([a.format(P=path) for a in argv])
                except SystemExit as exc:
                    status = exc.code
            after = snapshot(root)
        finally:
            for p in (root / "out", root):  # let the cleanup remove read-only places
                if p.is_dir() and not p.is_symlink():
                    p.chmod(0o755)
            if (root / "out").is_file() and not (root / "out").is_symlink():
                (root / "out").chmod(0o644)
        text = out.getvalue() + err.getvalue()
        assert "Traceback" not in text, text
        if status != 0:
            lines = err.getvalue().strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"catchmap {argv[0]}: "), text
            assert changed(before, after) == [], f"{place}: refused, yet something changed"
            return
        assert changed(before, after, _named(root, path)) == [], f"{place}: wrote elsewhere"
        # A user's file survives unless it is the very file the command was told to write.
        named_file = _named(root, path) if kind == "file" else ()
        theirs = [k for k, v in before.items() if v[0] == "file" and v[2] == b"the user's"]
        lost = [k for k in theirs if k not in named_file and after.get(k) != before[k]]
        assert lost == [], f"{place}: the user's {lost} changed"
        written = Path(os.path.realpath(path))
        if kind == "file":
            assert written.is_file() and written.stat().st_size > 0
            if path.is_symlink():
                assert (root / "out").is_symlink(), "a symlink is written through, kept"
        else:
            assert written.is_dir() and (written / MARKER).is_file()
