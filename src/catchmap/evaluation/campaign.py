"""Campaigns: many throws through one rig per worker process, summarized."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.evaluation.record import ThrowRecord
from catchmap.evaluation.stats import Summary, summarize

# One rig per worker process, built by the pool's initializer.
_WORKER: dict = {}


def _init_worker(rig_options: dict, trace_dir) -> None:
    _WORKER["rig"] = build_rig(**rig_options)
    _WORKER["trace_dir"] = trace_dir


def _run_one(throw: Throw) -> ThrowRecord:
    trace_dir = _WORKER["trace_dir"]
    trace = [] if trace_dir is not None else None
    record = run_throw(throw, rig=_WORKER["rig"], trace=trace)
    if trace:
        write_trace(Path(trace_dir) / f"{throw.name}.csv", throw.name, trace)
    return record


def write_trace(path: Path, name: str, trace: list) -> None:
    """The simulated ball's centre at every step, as a throw file in the throw's time base."""
    from catchmap.ball.throw_file import write_throw

    t = np.array([row[0] for row in trace])
    p = np.array([row[1] for row in trace])
    comment = f"catchmap eval --trace: the simulated ball of throw {name}, every 1 ms step"
    write_throw(path, Throw(t, p, name), comment=comment)


def _records(throws, workers, rig_options, trace_dir):
    """Each throw's record, in order, as they finish."""
    if workers <= 1:
        _init_worker(rig_options, trace_dir)
        for throw in throws:
            yield _run_one(throw)
        return
    import multiprocessing as mp

    context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    init = (rig_options, trace_dir)
    with context.Pool(workers, initializer=_init_worker, initargs=init) as pool:
        yield from pool.imap(_run_one, throws, chunksize=4)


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
) -> tuple[list[ThrowRecord], Summary]:
    """Run every throw (in parallel over ``workers`` processes) and summarize.

    Args:
        trace_dir: write each throw's simulated ball there (``<name>.csv``, throw files).
        mapping_path: the learned mapping file (default: the shipped one for ``profile``).
        vision, vision_config, estimator_config: what the controller sees; see
            :func:`catchmap.evaluation.episode.build_rig`.
    """
    rig_options = {
        "profile": profile,
        "mapping_path": mapping_path,
        "vision": vision,
        "vision_config": vision_config,
        "estimator_config": estimator_config,
    }
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(throws), desc="throws", unit="throw")
    records: list[ThrowRecord] = []
    for record in _records(throws, workers, rig_options, trace_dir):
        records.append(record)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return records, summarize(records, time.perf_counter() - start)
