"""Campaigns: many throws through one rig per worker (local processes or Ray actors), each
finished throw streamed to a JSON Lines file so that nothing finished is lost, summarized."""

from __future__ import annotations

import json
import os
import signal
import socket
import sys
import time
import traceback
from contextlib import closing, contextmanager
from dataclasses import MISSING, fields, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.errors import CatchmapError
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.evaluation.record import RECORD_VERSION, ThrowRecord, json_ready, record_dict
from catchmap.evaluation.stats import Summary, summarize
from catchmap.evaluation.timing import CycleLog, CycleTimes, CycleTotals
from catchmap.files import raise_if_interrupted, signals_latched
from catchmap.reading import integer, number, parse_json, shown

BACKENDS = ("process", "ray")
# How long a Ray cluster's head may take to accept a connection [s]; one that does not
# is not there (a closed port refuses at once).
RAY_CONNECT_S = 5.0
# A stream's bounds: no campaign has more throws, no record longer text or more joints.
MAX_STREAM_INDEX = 2**63 - 1
MAX_STREAM_TEXT = 100_000
MAX_STREAM_JOINTS = 16
MAX_STREAM_STEPS = 10**12
STREAM_FIX = "remove the file, or write to another one"


class Finished(NamedTuple):
    """A finished throw: its record, the 1 ms steps simulated, its trace when asked for
    (``(t [s], ball centre [m])`` at every step), and its controller's cycle times (None:
    not run here, e.g. kept from a stream)."""

    record: ThrowRecord
    sim_steps: int
    trace: list | None = None
    cycles: CycleTimes | None = None


class Runner:
    """One rig, built once (it is expensive), that runs throws: what each worker holds.

    Args:
        rig_options: keywords of :func:`catchmap.evaluation.episode.build_rig`.
        keep_trace: return each throw's trace with its record.
    """

    def __init__(self, rig_options: dict, keep_trace: bool = False) -> None:
        self.rig = build_rig(**rig_options)
        self.keep_trace = keep_trace

    def run(self, throw: Throw) -> Finished:
        """Run one throw. An exception inside it becomes the throw's ``error`` record, so
        that one throw cannot stop a campaign."""
        trace, cycles = ([] if self.keep_trace else None), CycleLog()
        try:
            record = run_throw(throw, rig=self.rig, trace=trace, cycles=cycles)
        except Exception as exc:
            record = ThrowRecord.failed(throw.name, self.rig.robot.nq, describe(exc))
        return Finished(record, record.sim_steps, trace, CycleTimes.of_throw(cycles))


def describe(exc: BaseException) -> str:
    """An exception in one line: its type, its message and where it was raised."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    message = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {message}{where}"


# One runner per worker process, built by the pool's initializer.
_WORKER: dict = {}


def _init_worker(rig_options: dict, keep_trace: bool, parent: int) -> None:
    # Ctrl-C reaches the whole process group: the parent alone handles it (keeps the
    # finished throws, stops the pool); a worker would only print a traceback. SIGTERM
    # (the pool's end, or one sent to the group) ends a worker at once and quietly: it
    # must not inherit the parent's handler, which raises KeyboardInterrupt.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _end_with(parent)
    try:
        _WORKER["runner"] = Runner(rig_options, keep_trace)
    except Exception as exc:  # the pool would start a new worker for ever: report it
        _WORKER["error"] = exc


def _end_with(parent: int) -> None:
    """End this worker (SIGTERM) when its parent process ends, however it ends: a worker
    left behind would finish its throws and die on a BrokenPipeError traceback sending
    them. Linux's parent-death signal; elsewhere, a worker whose parent is gone ends
    before its next throw (:func:`_run_one`)."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    _WORKER["parent"] = parent
    if os.getppid() != parent:  # it ended before the signal was asked for
        os._exit(0)


def _run_one(throw: Throw) -> Finished:
    if os.getppid() != _WORKER["parent"]:
        os._exit(0)  # the parent is gone: nobody will read this throw
    if "error" in _WORKER:
        raise _WORKER["error"]  # the rig could not be built: the parent says why
    return _WORKER["runner"].run(throw)


def _process_results(throws, workers: int, rig_options: dict, keep_trace: bool):
    """Each throw finished, in order, over ``workers`` local processes (1: this one)."""
    if workers <= 1:
        runner = Runner(rig_options, keep_trace)
        for throw in throws:
            yield runner.run(throw)
        return
    import multiprocessing as mp

    context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    init = (rig_options, keep_trace, os.getpid())
    with context.Pool(workers, initializer=_init_worker, initargs=init) as pool:
        yield from pool.imap(_run_one, throws, chunksize=4)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise CatchmapError("--backend ray needs Ray: pip install 'catchmap[ray]'") from None
    return ray


def ray_address(address: str) -> tuple[str, int]:
    """The (host, port) of a Ray cluster's address, ``HOST:PORT`` (``ray://HOST:PORT``:
    Ray Client's).

    Raises:
        CatchmapError: anything else, in one line.
    """
    text = address.removeprefix("ray://")
    host, colon, port = text.rpartition(":")
    if host.startswith("[") and host.endswith("]"):  # [IPv6]:PORT
        host = host[1:-1]
    valid = port.isascii() and port.isdigit() and len(port) <= 5 and 1 <= int(port) <= 65535
    if not (colon and host and valid) or any(c.isspace() for c in host):
        raise CatchmapError(
            f"--address {address!r} is not a Ray cluster's address HOST:PORT (a port in "
            "1-65535); give its head node's, e.g. HEAD_HOST:6379"
        )
    return host, int(port)


def check_ray_address(address: str, timeout_s: float = RAY_CONNECT_S) -> None:
    """That something accepts connections at the Ray cluster's ``address`` within
    ``timeout_s`` [s] (Ray itself retries an address nobody answers at for minutes).

    Raises:
        CatchmapError: an address that is not ``HOST:PORT``, or nothing there.
    """
    host, port = ray_address(address)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        if isinstance(exc, ConnectionRefusedError):
            why = "nothing listens there"
        elif isinstance(exc, TimeoutError):
            why = f"no answer within {timeout_s:g} s"
        else:
            why = " ".join(str(exc.strerror or exc).split())[:200]
        raise CatchmapError(
            f"--address {address}: cannot reach a Ray cluster there ({why}); start one with "
            "`ray start --head` on that host, or leave --address out for a local Ray"
        ) from None


def _start_ray(ray, address: str | None, workers: int) -> None:
    """Connect to the Ray cluster at ``address``, or start a local Ray on loopback."""
    import logging

    options = {"include_dashboard": False, "logging_level": logging.WARNING}
    environment = {}
    if address is None:
        options.update(address="local", num_cpus=workers or None, _node_ip_address="127.0.0.1")
    else:
        options.update(address=address)
        # Something answers there (check_ray_address), but it may not be Ray: one try of
        # Ray's (about 35 s) says so, not its default of 20 (unless the user set it).
        environment = {"RAY_gcs_server_port_wait_time_s": "1"}
    try:
        with _environment(environment):
            ray.init(**options)
    except Exception as exc:  # Ray's own errors on a failed start are of many kinds
        message = " ".join(str(exc).split())[:200]
        if address is None:
            raise CatchmapError(
                f"cannot start a local Ray ({message}); use --backend process"
            ) from None
        raise CatchmapError(
            f"--address {address}: cannot connect to a Ray cluster there ({message}); "
            "start one with `ray start --head` or leave --address out for a local Ray"
        ) from None


@contextmanager
def _environment(values: dict):
    """``os.environ`` with ``values`` where it does not set them already, for the block."""
    added = {k: v for k, v in values.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def _portable(rig_options: dict) -> dict:
    """Rig options that mean the same on every node of a cluster: the mapping file read
    here, its contents sent, for a path may not exist on the other machines."""
    path = rig_options.get("mapping_path")
    if path is None:
        return rig_options
    from catchmap.arm.robot import Robot
    from catchmap.mapping.learned import load_mapping

    learned = load_mapping(path, Robot(rig_options["profile"]))
    return {**rig_options, "mapping_path": None, "learned": learned}


def _ray_results(throws, workers: int, rig_options: dict, keep_trace: bool, address):
    """Each throw finished, in order, over Ray actors that hold one rig each (local Ray
    with ``workers`` CPUs, or the cluster at ``address``: ``workers`` 0 uses all its CPUs)."""
    ray = _import_ray()
    from ray.util import ActorPool

    rig_options = _portable(rig_options)
    started_here = not ray.is_initialized()
    try:
        if started_here:
            _start_ray(ray, address, workers)
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        if workers > cpus:
            print(f"note: --workers {workers} capped at the {cpus} CPUs of the Ray cluster")
        actor = ray.remote(num_cpus=1)(Runner)
        runners = [actor.remote(rig_options, keep_trace) for _ in range(min(workers or cpus, cpus))]
        try:
            yield from ActorPool(runners).map(lambda a, throw: a.run.remote(throw), throws)
        except ray.exceptions.RayError as exc:
            message = " ".join(str(exc).split())[:200]
            raise CatchmapError(f"a Ray worker failed: {message}") from None
    finally:
        if started_here:
            ray.shutdown()


class RecordStream:
    """Finished throws as JSON Lines, a line written as each throw finishes, so that an
    interrupted or crashed campaign keeps them and a rerun resumes where it stopped.

    The first line names the campaign, ``{"catchmap_eval": <campaign>}``; each further
    line is a throw's record (:func:`catchmap.evaluation.record.record_dict`) with its
    ``index`` in the campaign and its ``sim_steps``. A last line cut short (the process
    killed while writing it) is dropped on resume; every other line is read through
    :mod:`catchmap.reading` and checked field by field (:func:`stream_record`).

    Args:
        path: the file. campaign: what identifies the campaign, JSON values (the throws'
            seed and family or file, the options that change a result); a resumed file must
            name the same. resume: continue the campaign the file holds (a missing file
            starts it); else the file must not hold one.

    Raises:
        CatchmapError: the file holds throws and ``resume`` is False; it holds another
            campaign; it is not such a file (a line that is not a record names the line).
    """

    def __init__(self, path, campaign: dict, resume: bool = False) -> None:
        self.path, self.campaign = Path(path), json_ready(campaign)
        # index -> (the line it was read from, None: written here; its record)
        self._lines: dict[int, tuple[int | None, ThrowRecord]] = {}
        self._good_bytes = 0  # the length of the file's complete lines
        self._file = None
        if self.path.exists() and not self.path.is_file():
            raise CatchmapError(
                f"{self.path} is not a regular file; give a file's path to stream the throws to"
            )
        exists = self.path.is_file() and self.path.stat().st_size > 0
        if exists and not resume:
            raise CatchmapError(
                f"{self.path} already exists; add --resume to continue the campaign it "
                "holds, or remove it to start again"
            )
        if exists:
            self._read()

    @property
    def count(self) -> int:
        """How many throws the file holds."""
        return len(self._lines)

    def _refuse(self, why: str):
        return CatchmapError(
            f"{self.path}: {why}; rerun with that campaign's arguments, or write to another file"
        )

    def _read(self) -> None:
        raw = self.path.read_bytes()
        lines = raw.split(b"\n")
        complete = lines[:-1]  # what follows the last newline is cut short, or empty
        header = _json_line(self.path, 1, complete[0]) if complete else None
        if not (isinstance(header, dict) and set(header) == {"catchmap_eval"}) or not (
            isinstance(header["catchmap_eval"], dict)
        ):
            raise CatchmapError(
                f"{self.path} is not a catchmap eval stream (no campaign on its first line); "
                f"{STREAM_FIX}"
            )
        header = header["catchmap_eval"]
        for key in sorted(set(header) | set(self.campaign)):
            theirs, ours = header.get(key), self.campaign.get(key)
            if theirs != ours:
                raise self._refuse(f"it holds another campaign ({key} {theirs} there, {ours} here)")
        for line_no, line in enumerate(complete[1:], start=2):
            where = f"{self.path}: line {line_no}"
            index, record = stream_record(_json_line(self.path, line_no, line), where)
            if index in self._lines:
                raise CatchmapError(
                    f"{where} holds throw {index} again (line {self._lines[index][0]} "
                    f"holds it); {STREAM_FIX}"
                )
            self._lines[index] = (line_no, record)
        self._good_bytes = len(raw) - len(lines[-1])

    def recorded(self, throws: list[Throw]) -> dict[int, Finished]:
        """The throws the file holds, by index in ``throws``, checked to be theirs."""
        done = {}
        for index, (line_no, record) in self._lines.items():
            if not index < len(throws) or throws[index].name != record.name:
                raise self._refuse(
                    f"its line {line_no}, throw {index} {shown(record.name)}, is not one of "
                    "this campaign's"
                )
            done[index] = Finished(record, record.sim_steps)
        return done

    def append(self, index: int, finished: Finished) -> None:
        """Write one finished throw's line, flushed, so that it survives what comes next.

        Raises:
            CatchmapError: it cannot be written (a full disk): the file keeps the lines
                written before, and is closed.
        """
        try:
            if self._file is None:
                self._file = self.path.open("r+b" if self._good_bytes else "wb")
                self._file.truncate(self._good_bytes)
                self._file.seek(self._good_bytes)
                if not self._good_bytes:
                    self._file.write(self._line({"catchmap_eval": self.campaign}))
            line = {"index": index, **record_dict(finished.record)}
            self._file.write(self._line(line))
            self._file.flush()
        except OSError as exc:
            self.abandon()  # its buffer would fail again on close, hiding this error
            raise CatchmapError(
                f"cannot write {self.path}: {exc.strerror or exc}; free some space there, "
                "or write to another file (--resume continues it)"
            ) from None
        self._lines[index] = (None, finished.record)

    @staticmethod
    def _line(doc: dict) -> bytes:
        return (json.dumps(json_ready(doc), allow_nan=False) + "\n").encode()

    def close(self) -> None:
        """Close the file.

        Raises:
            CatchmapError: closing it failed (what it held unwritten is lost).
        """
        file, self._file = self._file, None
        if file is not None:
            try:
                file.close()
            except OSError as exc:
                raise CatchmapError(
                    f"cannot write {self.path}: {exc.strerror or exc}; free some space there, "
                    "or write to another file (--resume continues it)"
                ) from None

    def abandon(self) -> None:
        """Close the file, its own errors ignored: another error is on its way, the first
        one, which is what is reported (what was flushed is kept)."""
        file, self._file = self._file, None
        if file is not None:
            try:
                file.close()
            except OSError:
                pass

    def remove(self) -> None:
        """Remove the file (its throws are kept elsewhere, in full)."""
        self.close()
        self.path.unlink(missing_ok=True)


def _json_line(path: Path, line_no: int, line: bytes):
    """A stream's line as a JSON value (bounded: :func:`catchmap.reading.parse_json`)."""
    where = f"{path}: line {line_no}"
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError:
        raise CatchmapError(f"{where} is not UTF-8 text; {STREAM_FIX}") from None
    return parse_json(text, where, CatchmapError, STREAM_FIX)


def stream_record(doc, where: str) -> tuple[int, ThrowRecord]:
    """A stream line's (index, record), every field checked to be what
    :meth:`RecordStream.append` writes: its type, a number finite (null: NaN), a count
    within its bounds, the reason one a record can have.

    Raises:
        CatchmapError: ``"<where>: <field> ..."`` for the first wrong field.
    """
    from catchmap.evaluation.monitor import MISS_REASONS

    if not isinstance(doc, dict):
        raise CatchmapError(f"{where} is not a throw's record ({shown(doc)}); {STREAM_FIX}")
    index = integer(
        doc.get("index"), f"{where}: index", 0, MAX_STREAM_INDEX, CatchmapError, STREAM_FIX
    )
    known = {f.name: f for f in fields(ThrowRecord)}
    for key in doc:
        if key != "index" and key not in known:
            raise CatchmapError(f"{where}: {shown(key)} is not a record's field; {STREAM_FIX}")
    values = {}
    for name, f in known.items():
        if name in doc:
            values[name] = _field(doc[name], f.type, f"{where}: {name}")
        elif f.default is MISSING:
            raise CatchmapError(f"{where}: the record has no {name!r}; {STREAM_FIX}")
    record = ThrowRecord(**values)
    reasons = ("", *MISS_REASONS, "unreachable", "error")
    if record.reason not in reasons or record.success != (record.reason == ""):
        raise CatchmapError(
            f"{where}: reason {shown(record.reason)} with success {record.success} is no "
            f'record\'s (a catch has reason "", a miss one of {", ".join(reasons[1:])}); '
            f"{STREAM_FIX}"
        )
    return index, record


def _field(value, kind: str, where: str):
    """A record's field of type ``kind`` (its annotation) from a stream's JSON value."""
    if kind == "str":
        if not isinstance(value, str) or len(value) > MAX_STREAM_TEXT:
            raise CatchmapError(
                f"{where} must be text of at most {MAX_STREAM_TEXT} characters, got "
                f"{shown(value)}; {STREAM_FIX}"
            )
        return value
    if kind in ("bool", "bool | None"):
        if not (isinstance(value, bool) or (value is None and kind == "bool | None")):
            also = " or null" if kind == "bool | None" else ""
            raise CatchmapError(
                f"{where} must be true or false{also}, got {shown(value)}; {STREAM_FIX}"
            )
        return value
    if kind == "int":
        return integer(value, where, 0, MAX_STREAM_STEPS, CatchmapError, STREAM_FIX)
    if kind in ("float", "float | None"):
        if value is None:
            return None if kind == "float | None" else float("nan")
        return number(value, where, -1e300, 1e300, CatchmapError, STREAM_FIX)
    if kind == "list":
        if not isinstance(value, list) or not 1 <= len(value) <= MAX_STREAM_JOINTS:
            raise CatchmapError(
                f"{where} must be a list of 1 to {MAX_STREAM_JOINTS} numbers, got "
                f"{shown(value)}; {STREAM_FIX}"
            )
        return [_field(v, "float", f"{where}[{k}]") for k, v in enumerate(value)]
    raise TypeError(f"a record's field of type {kind} has no check")  # a new field: add one


def throws_digest(throws: list) -> str:
    """A digest of the throws as read (names, times, positions, aims): a stream resumed
    after a throw file changed is another campaign's."""
    import hashlib

    digest = hashlib.sha256()
    for throw in throws:
        digest.update(throw.name.encode("utf-8", "surrogateescape") + b"\0")
        for array in (throw.t_s, throw.p_world, throw.p_aim):
            if array is not None:
                digest.update(np.ascontiguousarray(array, dtype=float).tobytes())
            digest.update(b"\1")
    return digest.hexdigest()


def identity(
    throws: list,
    *,
    throws_path,
    scenario,
    seed,
    profile: str,
    controller: str,
    mapping_path,
    vision: str,
    vision_config,
    first_seen_m: float | None = None,
    joint_config: dict | None = None,
) -> dict:
    """What identifies a campaign, as its stream's header holds it: a stream resumed must
    have been written for the same throws (generated: family, seed and count; read: their
    path and content), arm profile, controller, mapping file (path and content), vision
    and cameras, the joints (encoders, actuation), the records' version
    (:data:`catchmap.evaluation.record.RECORD_VERSION`), and (a ``--sweep distance``
    point) the distance the ball is first seen."""
    import hashlib

    generated = throws_path is None
    mapping = None
    if mapping_path is not None:
        sha = hashlib.sha256(Path(mapping_path).read_bytes()).hexdigest()
        mapping = {"path": str(mapping_path), "sha256": sha}
    campaign = {
        "throws": None if generated else str(throws_path),
        "throws_sha256": None if generated else throws_digest(throws),
        "scenario": (scenario or "paper") if generated else None,
        "seed": seed if generated else None,
        "n": len(throws),
        "profile": profile,
        "controller": controller,
        "mapping": mapping,
        "vision": vision,
        "vision_config": vars(vision_config) if vision != "ideal" else None,
        "record_version": RECORD_VERSION,
        "joint_config": json_ready(joint_config),
    }
    if first_seen_m is not None:
        campaign["first_seen_m"] = first_seen_m
    return campaign


def write_trace(path: Path, name: str, trace: list) -> None:
    """The simulated ball's centre at every step, as a throw file in the throw's time base."""
    from catchmap.ball.throw_file import write_throw

    t = np.array([row[0] for row in trace])
    p = np.array([row[1] for row in trace])
    comment = f"catchmap eval --trace: the simulated ball of throw {name}, every 1 ms step"
    write_throw(path, Throw(t, p, name), comment=comment)


def evaluate_many(
    throws: list[Throw],
    profile: str = "highspeed",
    mapping_path=None,
    workers: int = 1,
    progress: bool = False,
    vision: str = "ideal",
    vision_config=None,
    estimator_config=None,
    trace_dir: Path | None = None,
    backend: str = "process",
    address: str | None = None,
    stream: RecordStream | None = None,
    controller: str = "direct",
    joint_config=None,
) -> tuple[list[ThrowRecord], Summary]:
    """Run every throw (in parallel over ``workers``) and summarize.

    Args:
        mapping_path: the learned mapping file (default: the shipped one for ``profile``).
        vision, vision_config, estimator_config: what the controller sees; see
            :func:`catchmap.evaluation.episode.build_rig`.
        trace_dir: write each throw's simulated ball there (``<name>.csv``, throw files).
        backend: ``process`` (local worker processes; 1: this process) or ``ray`` (Ray
            actors, one rig each; a local Ray on loopback, or the cluster at ``address``).
        stream: write each finished throw there as it finishes; the throws it already
            holds are not run again.
        controller: the controller's name (:mod:`catchmap.control.registry`).
        joint_config: the encoders, velocity estimate and actuation the controller has
            (:class:`catchmap.sim.joints.JointConfig`; default a real WAM's).

    Returns:
        every throw's record, in order, and their summary (``seconds`` and the throughput
        of this run's throws; ``sim_steps`` of them all).

    Raises:
        KeyboardInterrupt: as given; the finished throws are in ``stream``.
    """
    if backend not in BACKENDS:
        raise CatchmapError(f"backend must be one of {', '.join(BACKENDS)}, got {backend}")
    if address is not None:
        ray_address(address)
    rig_options = {"profile": profile, "mapping_path": mapping_path, "vision": vision}
    rig_options |= {"vision_config": vision_config, "estimator_config": estimator_config}
    rig_options |= {"controller_name": controller, "joint_config": joint_config}
    finished = stream.recorded(throws) if stream is not None else {}
    todo = [i for i in range(len(throws)) if i not in finished]
    pending = [throws[i] for i in todo]
    if pending and backend == "ray" and address is not None:
        check_ray_address(address)
    start, timed = time.perf_counter(), CycleTotals()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(throws), initial=len(finished), desc="throws", unit="throw")
    if not pending:  # all kept already: no workers to start
        results = (done for done in ())
    elif backend == "ray":
        results = _ray_results(pending, workers, rig_options, trace_dir is not None, address)
    else:
        results = _process_results(pending, workers, rig_options, trace_dir is not None)
    try:
        with signals_latched():
            indexed = zip(todo, results, strict=False)
            _collect(indexed, results, finished, (stream, trace_dir, bar, timed))
    except BaseException:
        if stream is not None:
            stream.abandon()  # the error on its way is the one to report, not the file's
        raise
    finally:
        if bar is not None:
            bar.close()
        if stream is not None:
            stream.close()
    seconds = time.perf_counter() - start
    records = [finished[i].record for i in range(len(throws))]
    summary = summarize(records, seconds, sum(f.sim_steps for f in finished.values()))
    return records, replace(
        summary, throws_per_second=len(todo) / seconds, controller_cycle_us=timed.as_dict()
    )


def _collect(indexed, results, finished: dict, sinks) -> None:
    """Keep each finished throw as it comes: streamed first, then its trace, its cycle
    times added up, the bar; stop at the first throw after a Ctrl-C or SIGTERM, even one
    an extension swallowed. ``sinks``: (stream, trace folder, bar, cycle totals)."""
    stream, trace_dir, bar, timed = sinks
    with closing(results):
        for index, done in indexed:
            if stream is not None:
                stream.append(index, done)
            if done.trace:
                name = done.record.name
                write_trace(Path(trace_dir) / f"{name}.csv", name, done.trace)
            if done.cycles is not None:
                timed.add(done.cycles)
            finished[index] = done._replace(trace=None, cycles=None)
            if bar is not None:
                bar.update(1)
            raise_if_interrupted()
