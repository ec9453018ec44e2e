"""`catchmap learn`: trace the training throws, scale the basis, build eq. 11, solve, report."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from catchmap.arm.robot import Q_READY, Robot, model_hash
from catchmap.ball.flight import FlightStates, flight_states, fly_many
from catchmap.ball.scenarios import MAX_SEED, generate_throws
from catchmap.errors import CatchmapError, InvalidParameter, UnreachableThrow
from catchmap.learning.problem import ThrowData, build_problem, fit_scaling, prepare
from catchmap.learning.report import report_throw, summarize_reports
from catchmap.learning.solve import LearnResult, solve
from catchmap.mapping.learned import LearnedMapping
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.spec import MAX_DEGREE, MappingSpec
from catchmap.mapping.trace import trace_throw
from catchmap.reading import integer, number

MAX_TRAIN_THROWS = 1000
"""Most training throws [throws]: each holds its monomials and their derivatives (0.1 MB at
N = 4, 2.6 MB at N = 12) and enters every solver iteration; the shipped mappings use 100."""

MAX_HELDOUT_THROWS = 2000
"""Most held-out throws [throws], each traced and kept for the report like a training one
(about 4 min and 5 GB at N = 12); the default is 200."""


@dataclass(frozen=True)
class LearnConfig:
    """What `catchmap learn` does by default: the paper's scenario, seeded.

    Every field is checked at construction, before any work (`InvalidParameter`, one line
    naming the field, its flag and its range).

    Attributes:
        profile: arm profile. n_train, seed: training throws (generated, unless given), in
            [3, `MAX_TRAIN_THROWS`]; seeds in [0, `MAX_SEED`].
        n_heldout, heldout_seed: held-out throws, another seed, for the report; n_heldout in
            [0, `MAX_HELDOUT_THROWS`].
        degree: polynomial order N, in [2, `MAX_DEGREE`] as mapping files hold it.
        stride, margin: see :func:`catchmap.learning.problem.build_problem`, stride in
            [1, 100] samples, margin in [0.01, 1] of each limit; max_iter: the solver's cap,
            in [1, 10000].
        exclude_ratio: a training throw whose unoptimized motion (α* = 0 with its start
            correction) needs more than this multiple of what its catch alone needs (or of
            a limit, when the catch is within the limits) is reported, not learned; in
            [1, 1000].
    """

    profile: str = "highspeed"
    n_train: int = 100
    seed: int = 1
    n_heldout: int = 200
    heldout_seed: int = 1001
    degree: int = 4
    stride: int = 4
    margin: float = 0.95
    max_iter: int = 100
    exclude_ratio: float = 3.0

    def __post_init__(self) -> None:
        from catchmap.arm.profiles import PROFILES

        if not isinstance(self.profile, str) or self.profile not in PROFILES:
            raise InvalidParameter(
                f"profile (--profile) must be one of {', '.join(sorted(PROFILES))}, "
                f"got {self.profile!r}"
            )
        for name, flag, low, high, fix in (
            ("n_train", "--n", 3, MAX_TRAIN_THROWS, "learn from fewer throws"),
            ("seed", "--seed", 0, MAX_SEED, "pick another seed"),
            ("n_heldout", "--heldout", 0, MAX_HELDOUT_THROWS, "report on fewer throws"),
            ("heldout_seed", "", 0, MAX_SEED, "pick another seed"),
            ("degree", "--degree", 2, MAX_DEGREE, "mapping files cap it (the paper's N is 4)"),
            ("stride", "", 1, 100, "keep every few samples"),
            ("max_iter", "", 1, 10_000, "cap the solver's iterations"),
        ):
            where = f"{name} ({flag})" if flag else name
            integer(getattr(self, name), where, low, high, InvalidParameter, fix)
        number(self.margin, "margin", 0.01, 1.0, InvalidParameter, "a fraction of each limit")
        number(self.exclude_ratio, "exclude_ratio", 1.0, 1000.0, InvalidParameter, "a ratio")


def _flights(throws) -> list[FlightStates]:
    """Every throw's flight at 1 kHz, the generated ones flown in one batch: the integration
    is per ball, so each flight is the one :func:`flight_states` gives, in a fraction of
    the time."""
    generated = [t for t in throws if t.generated]
    flown = {}
    if generated:
        dt_s = 1e-3
        durations = [float(t.t_s[-1] - t.t_s[0]) for t in generated]
        t_s, p, v, a = fly_many(generated, max(durations), dt_s)
        for b, (throw, duration) in enumerate(zip(generated, durations, strict=True)):
            n = round(duration / dt_s) + 1
            flown[id(throw)] = FlightStates(
                t_s[:n] + float(throw.t_s[0]), p[:n, b], v[:n, b], a[:n, b]
            )
    return [flown[id(t)] if id(t) in flown else flight_states(t) for t in throws]


def _trace_all(mapping, throws, fast, desc, progress):
    pairs = list(zip(throws, _flights(throws), strict=True))
    if progress:
        from tqdm import tqdm

        pairs = tqdm(pairs, desc=desc, unit="throw", leave=False)
    traces, skipped, speeds = [], [], []
    for throw, states in pairs:
        try:
            traces.append(trace_throw(mapping, states, throw.name, fast=fast))
        except UnreachableThrow as exc:
            skipped.append(str(exc))
            continue
        k = min(int(np.searchsorted(states.t_s, traces[-1].t_s[0])), len(states.t_s) - 1)
        speeds.append(float(np.linalg.norm(states.v[k])))
    return traces, skipped, speeds


def _split_hopeless(robot, mapping, datas, exclude_ratio):
    """A throw whose start correction alone asks several times a limit (a ball first seen
    close to the catching surface) would take the slack for itself and leave the others
    unoptimized: such throws are reported, not learned from. The joint speed at the catch
    is the same for every α (DESIGN §1), so a throw is judged against what its catch
    needs, not against the limit alone: an arm too slow for every catch (``stock``) still
    learns the best α under its limits."""

    def demand(d: ThrowData) -> float:
        report = report_throw(robot, d, mapping.zero_alpha())
        needed = max(float(np.max(report.peak_tau)), float(np.max(report.peak_qd)))
        return needed / max(report.catch_speed_ratio, 1.0)

    hopeless = [d for d in datas if demand(d) > exclude_ratio]
    learned_from = [d for d in datas if not any(d is h for h in hopeless)]
    if len(learned_from) < 3:
        raise CatchmapError(
            f"only {len(learned_from)} training throws can be brought near the limits (the "
            f"others' start corrections need more than {exclude_ratio:g}x a limit); give "
            "throws first seen farther from the arm"
        )
    return learned_from, hopeless


def _solver_summary(result: LearnResult) -> dict:
    return {
        "method": "SQP (Gauss-Newton model, samplewise limits, QP by DAQP)",
        "status": result.status,
        "converged": result.is_optimal(),
        "iterations": result.iterations,
        "seconds": round(result.seconds, 3),
        "objective": result.objective,
        # Strict JSON: a solve that stopped before its first step has no residual.
        "kkt_residual": result.kkt_residual if np.isfinite(result.kkt_residual) else None,
        "slack": result.slack,
    }


def _notes(train: dict) -> list[str]:
    """What a reader of the summary must know: limits no α can meet."""
    notes = []
    if train["catch_feasible_fraction"] < 1.0:
        notes.append(
            f"{1.0 - train['catch_feasible_fraction']:.0%} of the training throws cannot be "
            f"caught within this arm's speed limits: the catch alone needs up to "
            f"{train['catch_speed_ratio_max']:.2f}x a speed limit, whatever α is (DESIGN §1)"
        )
    if train["within_limits_fraction"] == 0.0:
        notes.append("no training throw runs within all limits under the learned α*")
    return notes


def _training_traces(config, robot, mapping, fast, train_throws, progress):
    if train_throws is None:
        train_throws = generate_throws(config.n_train, seed=config.seed, robot=robot)
        source = {"generated": True, "n": config.n_train, "seed": config.seed}
    else:
        source = {"generated": False, "names": [t.name for t in train_throws]}
    traces, skipped, speeds = _trace_all(mapping, train_throws, fast, "tracing throws", progress)
    if len(traces) < 3:
        raise CatchmapError(
            f"only {len(traces)} of {len(train_throws)} training throws reach the catching "
            "surface; give throws that fly toward the arm"
        )
    return traces, skipped, speeds, source


def _heldout_summary(config, robot, mapping, fast, alpha, progress) -> dict:
    held = generate_throws(config.n_heldout, seed=config.heldout_seed, robot=robot)
    held_traces, held_skipped, _ = _trace_all(mapping, held, fast, "held-out throws", progress)
    held_datas = [prepare(mapping, t) for t in held_traces]
    return {
        **summarize_reports(robot, held_datas, alpha),
        "seed": config.heldout_seed,
        "skipped": held_skipped,
    }


def _meta(config, robot, source, learned_speeds, summary) -> dict:
    return {
        "weights": "K_tau = diag(1/tau_max^2), K_omega = diag(1/omega_max^2)",
        "start_state": {"q": Q_READY.tolist(), "qd": [0.0] * robot.nq},
        "training": {
            **source,
            "stride": config.stride,
            "margin": config.margin,
            # The ball's speed at the motion start over the flights learned from: the
            # controller uses α* within it (ControllerConfig.learned_speed_margin).
            "start_speed_mps": [round(min(learned_speeds), 4), round(max(learned_speeds), 4)],
        },
        "summary": summary,
    }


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

    if train_throws is not None and len(train_throws) > MAX_TRAIN_THROWS:
        raise InvalidParameter(
            f"{len(train_throws)} training throws (--throws) are more than "
            f"{MAX_TRAIN_THROWS}; learn from fewer"
        )
    start = time.perf_counter()
    robot = Robot(config.profile)
    mapping = Mapping(robot, MappingSpec(degree=config.degree))
    fast = FastTrace(mapping)
    traces, skipped, speeds, source = _training_traces(
        config, robot, mapping, fast, train_throws, progress
    )
    mapping = Mapping(robot, fit_scaling(mapping.spec, traces))
    datas = [prepare(mapping, t) for t in traces]
    learned_from, hopeless = _split_hopeless(robot, mapping, datas, config.exclude_ratio)
    speed_of = {id(d): v for d, v in zip(datas, speeds, strict=True)}
    learned_speeds = [speed_of[id(d)] for d in learned_from]
    problem = build_problem(mapping, learned_from, stride=config.stride, margin=config.margin)
    result = solve(problem, max_iter=config.max_iter, progress=progress)
    summary = {"profile": config.profile, "solver": _solver_summary(result)}
    summary["train"] = {
        **summarize_reports(robot, datas, result.alpha),
        "skipped": skipped,
        "excluded": [
            f"{d.trace.name}: its start correction needs more than "
            f"{config.exclude_ratio:g}x a limit (or than its catch needs)"
            for d in hopeless
        ],
    }
    summary["notes"] = _notes(summary["train"])
    if config.n_heldout > 0:
        summary["heldout"] = _heldout_summary(config, robot, mapping, fast, result.alpha, progress)
    summary["seconds"] = round(time.perf_counter() - start, 3)
    meta = _meta(config, robot, source, learned_speeds, summary)
    learned = LearnedMapping(
        mapping.spec, result.alpha, config.profile, model_hash(robot.urdf_path), meta
    )
    return learned, summary
