"""Campaigns: many throws through one rig per worker process, summarized."""

from __future__ import annotations

import time

from catchmap.ball.throw import Throw
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.evaluation.record import ThrowRecord
from catchmap.evaluation.stats import Summary, summarize

# One rig per worker process, built by the pool's initializer.
_WORKER: dict = {}


def _init_worker(rig_options: dict) -> None:
    _WORKER["rig"] = build_rig(**rig_options)


def _run_one(throw: Throw) -> ThrowRecord:
    return run_throw(throw, rig=_WORKER["rig"])


def _records(throws, workers, rig_options):
    """Each throw's record, in order, as they finish."""
    if workers <= 1:
        _init_worker(rig_options)
        for throw in throws:
            yield _run_one(throw)
        return
    import multiprocessing as mp

    context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with context.Pool(workers, initializer=_init_worker, initargs=(rig_options,)) as pool:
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
) -> tuple[list[ThrowRecord], Summary]:
    """Run every throw (in parallel over ``workers`` processes) and summarize.

    Args:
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
    for record in _records(throws, workers, rig_options):
        records.append(record)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return records, summarize(records, time.perf_counter() - start)
