"""`catchmap learn`: trace the training throws, scale the basis, build eq. 11, solve, report."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from catchmap.arm.robot import Q_READY, Robot, model_hash
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
from catchmap.errors import CatchmapError, UnreachableThrow
from catchmap.learning.problem import ThrowData, build_problem, fit_scaling, prepare
from catchmap.learning.report import report_throw, summarize_reports
from catchmap.learning.solve import LearnResult, solve
from catchmap.mapping.learned import LearnedMapping
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.spec import MappingSpec
from catchmap.mapping.trace import trace_throw


@dataclass(frozen=True)
class LearnConfig:
    """What `catchmap learn` does by default: the paper's scenario, seeded.

    Attributes:
        profile: arm profile. n_train, seed: training throws (generated, unless given).
        n_heldout, heldout_seed: held-out throws, another seed, for the report.
        degree: polynomial order N. stride, margin: see
            :func:`catchmap.learning.problem.build_problem`; max_iter: SLSQP's cap.
        exclude_ratio: a training throw whose unoptimized motion (α* = 0 with its start
            correction) needs more than this multiple of a limit is reported, not learned.
    """

    profile: str = "highspeed"
    n_train: int = 100
    seed: int = 1
    n_heldout: int = 200
    heldout_seed: int = 1001
    degree: int = 4
    stride: int = 4
    margin: float = 0.95
    max_iter: int = 150
    exclude_ratio: float = 3.0


def _trace_all(mapping, throws, fast, desc, progress):
    iterator = throws
    if progress:
        from tqdm import tqdm

        iterator = tqdm(throws, desc=desc, unit="throw", leave=False)
    traces, skipped = [], []
    for throw in iterator:
        try:
            traces.append(trace_throw(mapping, flight_states(throw), throw.name, fast=fast))
        except UnreachableThrow as exc:
            skipped.append(str(exc))
    return traces, skipped


def _split_hopeless(robot, mapping, datas, exclude_ratio):
    """A throw whose start correction alone asks several times a limit (a ball first seen
    close to the catching surface) would take the one slack for itself and leave the others
    unoptimized: such throws are reported, not learned from."""

    def demand(d: ThrowData) -> float:
        report = report_throw(robot, d, mapping.zero_alpha())
        return float(max(np.max(report.peak_tau), np.max(report.peak_qd)))

    hopeless = [d for d in datas if demand(d) > exclude_ratio]
    learned_from = [d for d in datas if not any(d is h for h in hopeless)]
    if len(learned_from) < 3:
        raise CatchmapError(
            f"only {len(learned_from)} training throws can be brought near the limits; give "
            "throws first seen farther from the arm"
        )
    return learned_from, hopeless


def _solver_summary(result: LearnResult) -> dict:
    return {
        "method": "SLSQP",
        "status": result.status,
        "success": result.success,
        "converged": result.is_optimal(),
        "iterations": result.iterations,
        "seconds": round(result.seconds, 3),
        "slack": result.slack,
    }


def _training_traces(config, robot, mapping, fast, train_throws, progress):
    if train_throws is None:
        train_throws = generate_throws(config.n_train, seed=config.seed, robot=robot)
        source = {"generated": True, "n": config.n_train, "seed": config.seed}
    else:
        source = {"generated": False, "names": [t.name for t in train_throws]}
    traces, skipped = _trace_all(mapping, train_throws, fast, "tracing throws", progress)
    if len(traces) < 3:
        raise CatchmapError(
            f"only {len(traces)} of {len(train_throws)} training throws reach the catching "
            "surface; give throws that fly toward the arm"
        )
    return traces, skipped, source


def learn_mapping(config: LearnConfig = LearnConfig(), train_throws=None, progress: bool = False):
    """The whole learning: trace, scale, correct, optimize α*, and report.

    Args:
        train_throws: throws to learn from (e.g. recorded ones); default: ``n_train``
            generated throws of seed ``seed``.

    Returns:
        the :class:`LearnedMapping` and a JSON-ready summary (``train``, ``heldout``,
        ``seconds``, solver status).
    """
    from catchmap.mapping.fast import FastTrace

    start = time.perf_counter()
    robot = Robot(config.profile)
    mapping = Mapping(robot, MappingSpec(degree=config.degree))
    fast = FastTrace(mapping)
    traces, skipped, source = _training_traces(config, robot, mapping, fast, train_throws, progress)
    mapping = Mapping(robot, fit_scaling(mapping.spec, traces))
    datas = [prepare(mapping, t) for t in traces]
    learned_from, hopeless = _split_hopeless(robot, mapping, datas, config.exclude_ratio)
    problem = build_problem(mapping, learned_from, stride=config.stride, margin=config.margin)
    result = solve(problem, max_iter=config.max_iter, progress=progress)
    summary = {"profile": config.profile, "solver": _solver_summary(result)}
    summary["train"] = {
        **summarize_reports(robot, datas, result.alpha),
        "skipped": skipped,
        "excluded": [
            f"{d.trace.name}: its start correction alone needs more than "
            f"{config.exclude_ratio:g}x a limit"
            for d in hopeless
        ],
    }
    if config.n_heldout > 0:
        held = generate_throws(config.n_heldout, seed=config.heldout_seed, robot=robot)
        held_traces, held_skipped = _trace_all(mapping, held, fast, "held-out throws", progress)
        held_datas = [prepare(mapping, t) for t in held_traces]
        summary["heldout"] = {
            **summarize_reports(robot, held_datas, result.alpha),
            "seed": config.heldout_seed,
            "skipped": held_skipped,
        }
    summary["seconds"] = round(time.perf_counter() - start, 3)
    meta = {
        "weights": "K_tau = diag(1/tau_max^2), K_omega = diag(1/omega_max^2)",
        "start_state": {"q": Q_READY.tolist(), "qd": [0.0] * robot.nq},
        "training": {**source, "stride": config.stride, "margin": config.margin},
        "summary": summary,
    }
    learned = LearnedMapping(
        mapping.spec, result.alpha, config.profile, model_hash(robot.urdf_path), meta
    )
    return learned, summary
