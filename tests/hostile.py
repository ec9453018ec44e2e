"""What the fuzz suites assert of every hostile input, in one place.

A command given a hostile input either succeeds or refuses it in one line with a non-zero
exit, never prints a traceback, never hangs, and changes nothing but the outputs it names.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

from catchmap.__main__ import main


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder`` (not following symlinks): its kind, mode and content
    (a file's bytes, a symlink's target), keyed by relative path."""
    found = {}
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            path = Path(root) / name
            st = path.lstat()
            key = str(path.relative_to(folder))
            if stat.S_ISLNK(st.st_mode):
                found[key] = ("link", os.readlink(path))
            elif stat.S_ISREG(st.st_mode):
                found[key] = ("file", stat.S_IMODE(st.st_mode), path.read_bytes())
            else:
                found[key] = ("other", stat.S_IFMT(st.st_mode), stat.S_IMODE(st.st_mode))
    return found


def changed(before: dict, after: dict, outputs: tuple[str, ...] = ()) -> list[str]:
    """The entries that differ between two snapshots, leaving out ``outputs`` (relative
    paths a command named as its outputs) and everything under them."""

    def named(key: str) -> bool:
        return any(key == out or key.startswith(out.rstrip("/") + "/") for out in outputs)

    keys = set(before) | set(after)
    return sorted(k for k in keys if before.get(k) != after.get(k) and not named(k))


def one_line_refusal(err: str, command: str) -> str:
    """Assert that ``err`` is catchmap's one-line refusal of ``command``; the line."""
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"catchmap {command}: "), err
    return lines[0]


def run_in_process(argv: list[str], capsys) -> tuple[int, str, str]:
    """``main(argv)`` in this process: (status, stdout, stderr); a traceback fails."""
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own refusal
        status = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, out + err
    return status, out, err


def kept_on_disk(page) -> list[str]:
    """Route a Playwright page's requests so that only ``file://`` ones go through; the
    list it returns fills with the URLs of those that tried to leave the disk."""
    remote: list[str] = []

    def route(r):
        if r.request.url.startswith("file://"):
            r.continue_()
        else:
            remote.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    return remote


def run_command(argv: list[str], timeout_s: float = 60.0, **kwargs) -> subprocess.CompletedProcess:
    """``python -m catchmap argv`` in a child process, killed (and failed) after
    ``timeout_s``: for inputs that could hang or that need signals."""
    env = {**os.environ, **kwargs.pop("env", {})}
    return subprocess.run(
        [sys.executable, "-m", "catchmap", *argv],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env=env,
        **kwargs,
    )
