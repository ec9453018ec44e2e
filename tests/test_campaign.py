"""Campaigns lose nothing finished (a JSON Lines stream, resume, a failing throw kept),
write strict JSON, check their outputs first, and run the same on Ray as on processes."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import catchmap
from catchmap.__main__ import main
from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw_file import read_throws
from catchmap.evaluation import campaign
from catchmap.evaluation.campaign import evaluate_many
from catchmap.evaluation.record import ThrowRecord, record_dict, record_from_dict

EVAL = ["eval", "--scenario", "paper", "--seed", "4", "--vision", "ideal", "--workers", "1"]


def _refuse_constant(name):
    raise ValueError(f"not strict JSON: {name}")


def strict_json(text: str):
    """JSON that must be strict: NaN or Infinity anywhere is an error."""
    return json.loads(text, parse_constant=_refuse_constant)


def stream_lines(path: Path) -> list:
    return [strict_json(line) for line in path.read_text().splitlines()]


def _env() -> dict:
    """The environment of a child `catchmap`: these sources first on its path."""
    src = str(Path(catchmap.__file__).parents[1])
    return {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}


def test_records_survive_strict_json_and_come_back_the_same():
    for record in (
        ThrowRecord.unreachable("a", 4),
        ThrowRecord.failed("b", 4, "RuntimeError: boom (at x.py:1)"),
    ):
        doc = record_dict(record)
        text = json.dumps(doc, allow_nan=False)
        assert record_dict(record_from_dict(strict_json(text))) == doc
    assert "error" not in record_dict(ThrowRecord.unreachable("a", 4))
    assert record_dict(ThrowRecord.failed("b", 4, "x"))["reason"] == "error"


def test_a_resumed_campaign_gives_the_records_of_an_uninterrupted_one(tmp_path, monkeypatch):
    stream, full, resumed = tmp_path / "s.jsonl", tmp_path / "a.json", tmp_path / "b.json"
    trace = tmp_path / "trace"
    argv = [*EVAL, "--n", "3", "--jsonl", str(stream)]
    assert main([*argv, "--json", str(full), "--trace", str(trace)]) == 0
    lines = stream_lines(stream)
    assert lines[0]["catchmap_eval"]["seed"] == 4 and [d["index"] for d in lines[1:]] == [0, 1, 2]
    doc = strict_json(full.read_text())
    # sim_steps: every simulated 1 ms step, as many as the trace has rows.
    steps = [len(t.t_s) for t in read_throws(trace)]
    assert [d["sim_steps"] for d in lines[1:]] == steps and doc["sim_steps"] == sum(steps) > 0

    # As if killed while writing the third throw's line: two throws kept, a line cut short.
    kept = stream.read_text().splitlines(keepends=True)[:3]
    stream.write_text("".join(kept) + '{"index": 2, "name": "se')
    ran = []
    run = campaign.Runner.run
    monkeypatch.setattr(campaign.Runner, "run", lambda self, t: ran.append(t.name) or run(self, t))
    assert main([*argv, "--json", str(resumed), "--resume"]) == 0
    assert ran == [lines[3]["name"]], "only the throw not kept runs again"
    again = strict_json(resumed.read_text())
    assert again["throws"] == doc["throws"] and again["sim_steps"] == doc["sim_steps"]
    assert stream_lines(stream) == lines, "the cut line dropped, the throw's line written whole"
    # Every throw kept: a rerun builds no rig, runs nothing and still writes the summary.
    monkeypatch.setattr(campaign, "build_rig", lambda **_: pytest.fail("a rig for nothing"))
    assert main([*argv, "--json", str(resumed), "--resume"]) == 0
    assert strict_json(resumed.read_text())["throws"] == doc["throws"]


def test_a_stream_of_another_run_is_refused_in_one_line_and_left_alone(tmp_path, capsys):
    stream = tmp_path / "s.jsonl"
    assert main([*EVAL, "--n", "1", "--jsonl", str(stream)]) == 0
    capsys.readouterr()
    before = stream.read_bytes()
    other = tmp_path / "other.jsonl"
    other.write_text('{"name": "not a campaign"}\n')
    for argv, says in (
        ([*EVAL, "--n", "1", "--jsonl", str(stream)], "add --resume"),
        ([*EVAL, "--n", "2", "--jsonl", str(stream), "--resume"], "(n 1 there, 2 here)"),
        (
            [
                "eval",
                "--scenario",
                "paper",
                "--seed",
                "5",
                "--vision",
                "ideal",
                "--n",
                "1",
                "--jsonl",
                str(stream),
                "--resume",
            ],
            "(seed 4 there, 5 here)",
        ),
        ([*EVAL, "--n", "1", "--jsonl", str(other), "--resume"], "not a catchmap eval stream"),
    ):
        assert main(argv) == 1
        err = capsys.readouterr().err.strip()
        assert says in err and "\n" not in err, err
    assert stream.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.jsonl", "s.jsonl"]


def test_a_throw_that_raises_is_recorded_and_the_campaign_goes_on(tmp_path, monkeypatch):
    throws = generate_throws(3, seed=4)
    real = campaign.run_throw

    def run_throw(throw, **options):
        if throw.name == throws[1].name:
            raise RuntimeError("the simulation\nexploded")
        return real(throw, **options)

    monkeypatch.setattr(campaign, "run_throw", run_throw)
    out, stream = tmp_path / "e.json", tmp_path / "e.jsonl"
    assert main([*EVAL, "--n", "3", "--json", str(out), "--jsonl", str(stream)]) == 0
    doc = strict_json(out.read_text())
    failed = doc["throws"][1]
    assert doc["errors"] == 1 and "error" not in doc["miss_reasons"]
    assert failed["reason"] == "error" and failed["success"] is False
    assert failed["error"].startswith("RuntimeError: the simulation exploded (at test_campaign")
    assert failed["t0_s"] is None, "NaN written as null"
    assert all("error" not in d for i, d in enumerate(doc["throws"]) if i != 1)
    lines = stream_lines(stream)[1:]
    assert [d.get("error", "") for d in lines] == ["", failed["error"], ""]
    steps = [d["sim_steps"] for d in lines]
    assert steps[0] > 0 and steps[1] == 0 and steps[2] > 0, "no step counted for a throw not run"


def test_ctrl_c_keeps_finished_throws_and_says_how_to_resume(tmp_path):
    stream = tmp_path / "s.jsonl"
    child = _campaign_child(stream)
    os.killpg(child.pid, signal.SIGINT)  # Ctrl-C reaches the parent and its workers
    _, err = child.communicate(timeout=120)
    assert child.returncode == 130
    message = err.replace("\r", "\n").strip().splitlines()[-1]
    assert message.startswith("catchmap eval: interrupted: ")
    assert "--resume" in message and "Traceback" not in err, err
    lines = stream_lines(stream)
    assert len(lines) >= 3 and f"{len(lines) - 1} of 400 throws are kept" in message


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--jsonl", "{tmp}/missing/s.jsonl"], "--jsonl"),
        (["--json", "{tmp}/missing/e.json"], "--json {tmp}/missing/e.json"),
        (["--trace", "{tmp}/blocker"], "blocker is a file"),
        (["--trace", "{tmp}/blocker/sub"], "--trace"),
        (["--json", "{tmp}"], "is a folder"),
        (["--json", "{tmp}/e.json", "--jsonl", "{tmp}/e.json"], "different names"),
        (["--resume"], "--resume"),
        (["--address", "127.0.0.1:6379"], "--backend ray"),
    ],
)
def test_outputs_and_flags_are_checked_before_any_work(tmp_path, capsys, extra, says):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    extra = [e.format(tmp=tmp_path) for e in extra]
    assert main([*EVAL, "--n", "1", *extra]) == 1
    err = capsys.readouterr().err.strip()
    assert says.format(tmp=tmp_path) in err and "\n" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker"], "nothing written"


def test_workers_beyond_the_cores_are_capped_with_a_note(capsys):
    assert main(["eval", "--n", "1", "--vision", "ideal", "--workers", "1000"]) == 0
    assert f"--workers 1000 capped at the {os.cpu_count()} cores" in capsys.readouterr().out


def test_the_process_backend_never_imports_ray():
    code = (
        "import sys, catchmap, catchmap.__main__\n"
        "from catchmap.ball.scenarios import generate_throws\n"
        "from catchmap.evaluation.campaign import evaluate_many\n"
        "evaluate_many(generate_throws(1, seed=4))\n"
        "assert 'ray' not in sys.modules, 'ray imported'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True)
    assert result.returncode == 0, result.stderr.decode()


@pytest.mark.ray
def test_ray_backend_gives_the_process_backends_records():
    import ray  # the test extra installs it

    throws = generate_throws(3, seed=4)
    records, summary = evaluate_many(throws, workers=1)
    # A local Ray on loopback with 2 CPUs, started and shut down by the campaign.
    on_ray, ray_summary = evaluate_many(throws, workers=2, backend="ray")
    assert not ray.is_initialized()
    assert [record_dict(r) for r in on_ray] == [record_dict(r) for r in records]
    assert ray_summary.sim_steps == summary.sim_steps > 0


def test_a_latched_ctrl_c_stops_at_the_next_finished_throw_and_keeps_it():
    """CPython drops a KeyboardInterrupt raised inside a finalizer: the latch still stops
    the campaign, after keeping the throw that finished."""
    import os
    import signal

    from catchmap.evaluation.campaign import _collect
    from catchmap.evaluation.timing import CycleTotals
    from catchmap.files import signals_latched

    class Done:
        trace = cycles = None

        def _replace(self, **fields):
            return self

    finished = {}
    with pytest.raises(KeyboardInterrupt), signals_latched():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here, and its exception is lost
        except KeyboardInterrupt:
            pass
        results = (done for done in [Done(), Done(), Done()])
        _collect(enumerate(results), results, finished, (None, None, None, CycleTotals()))
    assert list(finished) == [0]


def test_a_throw_whose_ball_jumps_is_an_error_and_the_campaign_goes_on(tmp_path):
    """Issue 27, H1: every other row at (50, 50, 50) made MuJoCo reset the scene, its
    clock back to 0, and the campaign replayed the throw for ever."""
    from catchmap.ball.throw import Throw
    from catchmap.ball.throw_file import write_throw
    from hostile import run_command

    folder = tmp_path / "throws"
    folder.mkdir()
    ordinary, base = generate_throws(2, seed=4)
    p = base.p_world.copy()
    p[1::2] = 50.0
    write_throw(folder / "a-jumps.csv", Throw(base.t_s, p, "a-jumps"))
    write_throw(folder / "b-ordinary.csv", Throw(ordinary.t_s, ordinary.p_world, "b-ordinary"))
    out = tmp_path / "e.json"
    argv = ["eval", "--throws", str(folder), "--vision", "ideal", "--workers", "1"]
    result = run_command([*argv, "--json", str(out)], timeout_s=60)
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    jumps, kept = strict_json(out.read_text())["throws"]
    assert jumps["reason"] == "error" and "\n" not in jumps["error"]
    assert jumps["error"].startswith("SimulationError: throw 'a-jumps': its recorded flight")
    assert kept["name"] == "b-ordinary" and "error" not in kept and kept["sim_steps"] > 0


@pytest.mark.parametrize(
    "address",
    ["127.0.0.1:99999", "127.0.0.1", "127.0.0.1:", ":6379", "head node:6379", "h:63x9", "h:٦٣"],
)
def test_an_address_that_is_not_host_port_is_refused_in_one_line(tmp_path, capsys, address):
    stream = tmp_path / "s.jsonl"
    argv = [*EVAL, "--n", "1", "--backend", "ray", "--address", address, "--jsonl", str(stream)]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert "is not a Ray cluster's address HOST:PORT" in err and "\n" not in err, err
    assert not stream.exists()


@pytest.mark.ray
def test_a_closed_port_is_refused_at_once_not_retried_for_ever():
    """Issue 27, H3: Ray retried `--address 127.0.0.1:1` without end (with its token
    authentication off, as a cluster started without it needs)."""
    from hostile import one_line_refusal, run_command

    argv = [*EVAL, "--n", "1", "--backend", "ray", "--address", "127.0.0.1:1"]
    result = run_command(argv, timeout_s=60, env={"RAY_AUTH_MODE": "disabled"})
    assert result.returncode == 1
    line = one_line_refusal(result.stderr.replace("\r", "\n").splitlines()[-1], "eval")
    assert "--address 127.0.0.1:1: cannot reach a Ray cluster there (nothing listens" in line


@pytest.fixture(scope="module")
def two_throw_stream(tmp_path_factory) -> bytes:
    stream = tmp_path_factory.mktemp("stream") / "s.jsonl"
    assert main([*EVAL, "--n", "2", "--jsonl", str(stream)]) == 0
    return stream.read_bytes()


def _edited(data: bytes, line: int, edit) -> bytes:
    lines = data.splitlines(keepends=True)
    lines[line - 1] = (json.dumps(edit(json.loads(lines[line - 1]))) + "\n").encode()
    return b"".join(lines)


@pytest.mark.parametrize(
    "line, edit, says",
    [
        (2, lambda d: {**d, "success": "yes"}, "line 2: success must be true or false"),
        (1, lambda d: {"catchmap_eval": 5}, "is not a catchmap eval stream"),
        (3, lambda d: {**d, "index": 1.5}, "line 3: index must be an integer"),
        (3, lambda d: {**d, "index": 0}, "line 3 holds throw 0 again (line 2 holds it)"),
        (2, lambda d: {**d, "t0_s": "0.1"}, "line 2: t0_s must be a finite number"),
        (2, lambda d: {**d, "peak_tau_ratio": {"a": 1}}, "line 2: peak_tau_ratio must be a list"),
        (2, lambda d: {**d, "sim_steps": -5}, "line 2: sim_steps must be an integer in"),
        (2, lambda d: {**d, "reason": "bored"}, 'line 2: reason "bored" (a string) with'),
        (2, lambda d: {**d, "extra": 1}, 'line 2: "extra" (a string) is not a record\'s field'),
        (2, lambda d: {k: v for k, v in d.items() if k != "reason"}, "the record has no 'reason'"),
        (2, lambda d: [d], "line 2 is not a throw's record"),
    ],
)
def test_a_stream_line_that_is_no_record_is_refused_naming_it(
    tmp_path, capsys, two_throw_stream, line, edit, says
):
    """Issue 27, C7/W6: `"success": "yes"` and `"index": 1.5` were taken as records, and a
    first line `{"catchmap_eval": 5}` raised a TypeError."""
    stream = tmp_path / "s.jsonl"
    stream.write_bytes(_edited(two_throw_stream, line, edit))
    before = stream.read_bytes()
    assert main([*EVAL, "--n", "2", "--jsonl", str(stream), "--resume"]) == 1
    err = capsys.readouterr().err.strip()
    assert says in err and str(stream) in err and "\n" not in err, err
    assert stream.read_bytes() == before


def test_a_full_disk_is_reported_in_one_line_not_masked_by_the_close(tmp_path, capsys, monkeypatch):
    """Issue 27, C8: the stream's close() flushed the line the disk had refused again, and
    its OSError replaced the one-line error."""
    import errno
    import io

    class FullDisk(io.RawIOBase):
        def writable(self):
            return True

        def seekable(self):
            return True

        def seek(self, offset, whence=0):
            return 0

        def truncate(self, size=None):
            return 0

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    stream, real_open = tmp_path / "s.jsonl", Path.open

    def open_on_a_full_disk(self, *args, **kwargs):
        return io.BufferedWriter(FullDisk()) if self == stream else real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", open_on_a_full_disk)
    assert main([*EVAL, "--n", "1", "--jsonl", str(stream)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"catchmap eval: error: cannot write {stream}: No space left"), err


def _campaign_child(stream: Path) -> subprocess.Popen:
    """A 400-throw campaign over two workers in a child of its own process group (as a
    terminal's foreground job), once three throws are in ``stream``: many more throws than
    it takes to see three finish, so that on a loaded machine (CI ran this once at a
    quarter of a core) it is still running when the signal comes."""
    argv = ["eval", "--n", "400", "--seed", "4", "--vision", "ideal", "--workers", "2"]
    child = subprocess.Popen(
        [sys.executable, "-m", "catchmap", *argv, "--jsonl", str(stream)],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 300  # a guard against a hang, not a timing
    while child.poll() is None and time.monotonic() < deadline:
        if stream.exists() and stream.read_text().count("\n") >= 3:
            break
        time.sleep(0.2)
    assert child.poll() is None, "the campaign ended before it could be stopped"
    return child


def test_sigterm_to_the_campaign_ends_it_as_ctrl_c_does_and_its_workers_quietly(tmp_path):
    """Issue 27, C14: the workers printed tracebacks (BrokenPipeError, or the parent's
    SIGTERM handler's KeyboardInterrupt, which they had inherited)."""
    stream = tmp_path / "s.jsonl"
    child = _campaign_child(stream)
    os.kill(child.pid, signal.SIGTERM)  # the parent alone, as a service manager does
    _, err = child.communicate(timeout=120)
    assert child.returncode == 130
    for said in ("Traceback", "BrokenPipeError", "KeyboardInterrupt"):
        assert said not in err, err
    message = err.replace("\r", "\n").strip().splitlines()[-1]
    lines = stream_lines(stream)
    assert message.startswith("catchmap eval: interrupted: ") and "--resume" in message
    assert len(lines) >= 3 and f"{len(lines) - 1} of 400 throws are kept" in message


def test_workers_end_with_their_campaign_when_it_is_killed(tmp_path):
    stream = tmp_path / "s.jsonl"
    child = _campaign_child(stream)
    os.kill(child.pid, signal.SIGKILL)
    # The workers hold the child's standard error open: it ends when they have ended.
    _, err = child.communicate(timeout=60)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
