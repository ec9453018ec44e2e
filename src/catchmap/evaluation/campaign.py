"""Campaigns: many throws through one rig per worker (local processes or Ray actors), each
finished throw streamed to a JSON Lines file so that nothing finished is lost, summarized."""

from __future__ import annotations

import json
import signal
import threading
import time
import traceback
from contextlib import closing, contextmanager
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.errors import CatchmapError
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.evaluation.record import ThrowRecord, json_ready, record_dict, record_from_dict
from catchmap.evaluation.stats import Summary, summarize

BACKENDS = ("process", "ray")


class Finished(NamedTuple):
    """A finished throw: its record, the 1 ms steps simulated, and its trace when asked
    for (``(t [s], ball centre [m])`` at every step)."""

    record: ThrowRecord
    sim_steps: int
    trace: list | None = None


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
        trace = [] if self.keep_trace else None
        try:
            record = run_throw(throw, rig=self.rig, trace=trace)
        except Exception as exc:
            record = ThrowRecord.failed(throw.name, self.rig.robot.nq, describe(exc))
        return Finished(record, record.sim_steps, trace)


def describe(exc: BaseException) -> str:
    """An exception in one line: its type, its message and where it was raised."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    message = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {message}{where}"


# One runner per worker process, built by the pool's initializer.
_WORKER: dict = {}


def _init_worker(rig_options: dict, keep_trace: bool) -> None:
    import signal

    # Ctrl-C reaches the whole process group: the parent alone handles it (keeps the
    # finished throws, stops the pool); a worker would only print a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER["runner"] = Runner(rig_options, keep_trace)


def _run_one(throw: Throw) -> Finished:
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
    init = (rig_options, keep_trace)
    with context.Pool(workers, initializer=_init_worker, initargs=init) as pool:
        yield from pool.imap(_run_one, throws, chunksize=4)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise CatchmapError("--backend ray needs Ray: pip install 'catchmap[ray]'") from None
    return ray


def _start_ray(ray, address: str | None, workers: int) -> None:
    """Connect to the Ray cluster at ``address``, or start a local Ray on loopback."""
    import logging

    options = {"include_dashboard": False, "logging_level": logging.WARNING}
    if address is None:
        options.update(address="local", num_cpus=workers or None, _node_ip_address="127.0.0.1")
    else:
        options.update(address=address)
    try:
        ray.init(**options)
    except (ConnectionError, ValueError, RuntimeError) as exc:
        message = " ".join(str(exc).split())[:200]
        raise CatchmapError(
            f"--address {address}: cannot connect to a Ray cluster there ({message}); "
            "start one with `ray start --head` or leave --address out for a local Ray"
        ) from None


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
    killed while writing it) is dropped on resume.

    Args:
        path: the file. campaign: what identifies the campaign, JSON values (the throws'
            seed and family or file, the options that change a result); a resumed file must
            name the same. resume: continue the campaign the file holds (a missing file
            starts it); else the file must not hold one.

    Raises:
        CatchmapError: the file holds throws and ``resume`` is False; it holds another
            campaign; it is not such a file.
    """

    def __init__(self, path, campaign: dict, resume: bool = False) -> None:
        self.path, self.campaign = Path(path), json_ready(campaign)
        self._lines: dict[int, dict] = {}
        self._good_bytes = 0  # the length of the file's complete lines
        self._file = None
        exists = self.path.is_file() and self.path.stat().st_size > 0
        if exists and not resume:
            raise CatchmapError(
                f"{self.path} holds an earlier run's throws; add --resume to continue it, "
                "or remove the file to start again"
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
        try:
            header = json.loads(complete[0])["catchmap_eval"]
        except (IndexError, ValueError, KeyError, TypeError):
            raise CatchmapError(
                f"{self.path} is not a catchmap eval stream (no campaign on its first line); "
                "remove it or write to another file"
            ) from None
        for key in sorted(set(header) | set(self.campaign)):
            theirs, ours = header.get(key), self.campaign.get(key)
            if theirs != ours:
                raise self._refuse(f"it holds another campaign ({key} {theirs} there, {ours} here)")
        for number, line in enumerate(complete[1:], start=2):
            try:
                doc = json.loads(line)
                self._lines[int(doc["index"])] = doc
            except (ValueError, KeyError, TypeError):
                raise CatchmapError(
                    f"{self.path}: line {number} is not a throw's record; remove the file"
                ) from None
        self._good_bytes = len(raw) - len(lines[-1])

    def recorded(self, throws: list[Throw]) -> dict[int, Finished]:
        """The throws the file holds, by index in ``throws``, checked to be theirs."""
        done = {}
        for index, doc in self._lines.items():
            name = doc.get("name")
            if not 0 <= index < len(throws) or throws[index].name != name:
                raise self._refuse(f"its throw {index} is {name}, not one of this campaign's")
            fields = {k: v for k, v in doc.items() if k != "index"}
            try:
                record = record_from_dict(fields)
                done[index] = Finished(record, record.sim_steps)
            except (KeyError, TypeError, ValueError):
                raise self._refuse(
                    f"its throw {index} is not a record this version reads"
                ) from None
        return done

    def append(self, index: int, finished: Finished) -> None:
        """Write one finished throw's line, flushed, so that it survives what comes next."""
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
            raise CatchmapError(f"cannot write {self.path}: {exc.strerror}") from None
        self._lines[index] = line

    @staticmethod
    def _line(doc: dict) -> bytes:
        return (json.dumps(json_ready(doc), allow_nan=False) + "\n").encode()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def remove(self) -> None:
        """Remove the file (its throws are kept elsewhere, in full)."""
        self.close()
        self.path.unlink(missing_ok=True)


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

    Returns:
        every throw's record, in order, and their summary (``seconds`` and the throughput
        of this run's throws; ``sim_steps`` of them all).

    Raises:
        KeyboardInterrupt: as given; the finished throws are in ``stream``.
    """
    if backend not in BACKENDS:
        raise CatchmapError(f"backend must be one of {', '.join(BACKENDS)}, got {backend}")
    rig_options = {
        "profile": profile,
        "mapping_path": mapping_path,
        "vision": vision,
        "vision_config": vision_config,
        "estimator_config": estimator_config,
        "controller_name": controller,
    }
    finished = stream.recorded(throws) if stream is not None else {}
    todo = [i for i in range(len(throws)) if i not in finished]
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(throws), initial=len(finished), desc="throws", unit="throw")
    pending = [throws[i] for i in todo]
    if not pending:  # all kept already: no workers to start
        results = (done for done in ())
    elif backend == "ray":
        results = _ray_results(pending, workers, rig_options, trace_dir is not None, address)
    else:
        results = _process_results(pending, workers, rig_options, trace_dir is not None)
    try:
        with _ctrl_c_latched() as interrupted:
            indexed = zip(todo, results, strict=False)
            _collect(indexed, results, finished, stream, trace_dir, bar, interrupted)
    finally:
        if bar is not None:
            bar.close()
        if stream is not None:
            stream.close()
    seconds = time.perf_counter() - start
    records = [finished[i].record for i in range(len(throws))]
    summary = summarize(records, seconds, sum(f.sim_steps for f in finished.values()))
    return records, replace(summary, throws_per_second=len(todo) / seconds)


@contextmanager
def _ctrl_c_latched():
    """While the campaign runs (in the main thread), a Ctrl-C is also latched: CPython
    drops a KeyboardInterrupt raised while a finalizer runs, and the campaign would then
    go on to the end; the latch stops it at the next finished throw. Yields the latch."""
    latch = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield latch
        return

    def latch_and_raise(signum, frame):
        latch.set()
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, latch_and_raise)
    try:
        yield latch
    finally:
        signal.signal(signal.SIGINT, previous)


def _collect(indexed, results, finished: dict, stream, trace_dir, bar, interrupted) -> None:
    """Keep each finished throw as it comes: streamed first, then its trace, the bar; stop
    at the first throw after a Ctrl-C (``interrupted``)."""
    with closing(results):
        for index, done in indexed:
            if stream is not None:
                stream.append(index, done)
            if done.trace:
                name = done.record.name
                write_trace(Path(trace_dir) / f"{name}.csv", name, done.trace)
            finished[index] = done._replace(trace=None)
            if bar is not None:
                bar.update(1)
            if interrupted.is_set():
                raise KeyboardInterrupt
