"""Ball-state estimation from triangulated measurements: a drag-aware extended Kalman filter.

The filter is the real-time core's (``core/src/estimator.cpp``, bound as
``catchmap._core.BallEstimator``); this module holds its settings and its Python face.
State (p, v) in the world frame; the prediction integrates the ball's flight model, so the
reported acceleration is the model's at the estimated velocity. Outliers are gated on the
Mahalanobis distance; lost frames are bridged by prediction; the track is confirmed (the
motion start t0) once the velocity is known well enough; a run of gated measurements that
is a flight of its own restarts the track on that new path.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from catchmap import _core
from catchmap.ball.flight import ball_model
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.control.types import BallState
from catchmap.errors import InvalidParameter


@dataclass(frozen=True)
class EstimatorConfig:
    """Filter settings.

    Attributes:
        meas_sigma_m: standard deviation of a triangulated position on each axis, where a
            measurement comes without its own covariance [m].
        accel_sigma: process noise, unmodelled acceleration (spin, drag error) [m/s²].
        init_speed_sigma: prior on the speed at the first measurement [m/s].
        confirm_speed_sigma: the track is confirmed when the velocity's standard deviation
            falls below this on every axis [m/s]. 0.3 was set when every measurement was
            taken to be 6 mm off on each axis, which understated the depth across the
            cameras' baseline (12.7 mm) and so the depth velocity's: told each
            measurement's covariance, 0.3 confirmed 3 ms later and caught 4 of 40 held-out
            `late` throws against 8 before; 0.45 gives them their old timing back (a throw
            seen from its release is confirmed sooner than before: docs/world.md, "What a
            measurement says about itself"). gate: Mahalanobis² bound for a measurement (3 dof).
        lost_after_s: without a measurement for this long the track is dropped [s].
        max_predict_s: the furthest ahead of its state the filter answers [s].
        manoeuvre_s: gated measurements in a row over this long, at least
            ``MANOEUVRE_SAMPLES`` of them, that are themselves a ballistic flight (a fit
            within 3 σ, at a plausible speed) are the ball on a new path (a deflection):
            the track restarts from them, still confirmed [s].
    """

    meas_sigma_m: float = 0.006
    accel_sigma: float = 1.0
    init_speed_sigma: float = 12.0
    confirm_speed_sigma: float = 0.45
    gate: float = 16.3  # chi² with 3 dof at 99.9 %
    lost_after_s: float = 0.1
    max_predict_s: float = 0.5
    manoeuvre_s: float = 0.008

    def __post_init__(self) -> None:
        if not all(getattr(self, f.name) > 0 for f in fields(self)):  # NaN is not > 0
            raise InvalidParameter("estimator settings must all be positive")


# What the filter holds to (the core's kMaxRangeM, kMaxSpeedMps, kManoeuvreSamples): a
# measured ball within this of the world origin [m], no faster than this between two
# samples [m/s]; a new path fitted to no fewer measurements than this (fewer, at a slow
# camera, give a velocity too uncertain to restart on: at 250 fps three over 8 ms lost 4
# of 40 catches).
MAX_RANGE_M = 50.0
MAX_SPEED_MPS = 100.0
MANOEUVRE_SAMPLES = 8
_SETTINGS = (
    "meas_sigma_m",
    "accel_sigma",
    "init_speed_sigma",
    "confirm_speed_sigma",
    "gate",
    "lost_after_s",
    "max_predict_s",
    "manoeuvre_s",
)


class BallEstimator:
    """The extended Kalman filter of the ball's flight: the core's
    (``core/src/estimator.cpp``), which checks every input and allocates nothing; this
    class turns Python values into its arrays.

    The prediction integrates the ball's flight model (gravity, quadratic drag and the
    Magnus lift of the ball's spin, where it has one) by RK4; its covariance follows the
    drag's linearization. Measurements arrive late (latency): the filter keeps its state
    at the last exposure time and predicts forward to now for the controller.
    """

    def __init__(
        self, config: EstimatorConfig = EstimatorConfig(), ball: BallParams = DEFAULT_BALL
    ) -> None:
        self.config, self.ball = config, ball
        settings = tuple(float(getattr(config, name)) for name in _SETTINGS)
        self._core = _core.BallEstimator(settings, ball_model(ball))
        self._out = np.empty(9)  # state_at's answer

    def reset(self) -> None:
        """Forget the track."""
        self._core.reset()

    def __deepcopy__(self, memo) -> BallEstimator:
        """A copy with the same track (the core's state copied whole)."""
        twin = BallEstimator.__new__(BallEstimator)
        twin.config, twin.ball, twin._out = self.config, self.ball, np.empty(9)
        twin._core = _core.BallEstimator(self._core)
        return twin

    def __getstate__(self) -> dict:
        if self._core.tracking:
            raise TypeError("a BallEstimator with a track cannot be pickled; reset() it first")
        return {"config": self.config, "ball": self.ball}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["config"], state["ball"])

    def update(self, t_s: float, p_meas: np.ndarray | None, cov: np.ndarray | None = None) -> bool:
        """Bring the filter to exposure time ``t_s`` and fuse a measurement (None: a lost or
        occluded frame) with its covariance ``cov`` [m²], shape (3, 3) (None, or one that
        is not a finite positive-definite 3 × 3: ``meas_sigma_m`` on every axis). A
        position that is not 3 finite floats within ``MAX_RANGE_M`` is no measurement; a
        time that is not finite or not after the state's is refused. Returns whether a
        measurement was taken."""
        try:
            t_s = float(t_s)
        except (TypeError, ValueError, OverflowError):
            return False
        return self._core.update(t_s, _array(p_meas, (3,)), _array(cov, (3, 3)))

    def state_at(self, time_s: float) -> BallState:
        """The ball's state predicted to ``time_s`` (latency compensated). Invalid until the
        track is confirmed, and for a time it cannot answer: before the state's own time
        (the filter does not keep its past) or more than ``max_predict_s`` after it."""
        try:
            known = self._core.state_at(float(time_s), self._out)
        except (TypeError, ValueError, OverflowError):
            known = False
        if not known:
            nan = np.full(3, np.nan)
            return BallState(time_s, nan, nan, nan, False)
        out = self._out
        return BallState(time_s, out[:3].copy(), out[3:6].copy(), out[6:].copy())

    # --- the track, read only ----------------------------------------------------------------

    @property
    def x(self) -> np.ndarray | None:
        """The state (p, v) at the filter's time, shape (6,); None without a track."""
        return self._core.state if self._core.tracking else None

    @property
    def covariance(self) -> np.ndarray | None:
        """The state covariance (p, v) at the filter's time, shape (6, 6)."""
        return self._core.covariance if self._core.tracking else None

    P = covariance

    @property
    def t_s(self) -> float | None:
        """The time the state refers to [s]; None without a track."""
        return self._core.time if self._core.tracking else None

    @property
    def t_last_meas(self) -> float | None:
        """The time of the last measurement taken [s]; None without a track."""
        return self._core.last_measurement if self._core.tracking else None

    @property
    def confirmed(self) -> bool:
        """Whether the track is confirmed (its velocity known well enough)."""
        return self._core.confirmed

    @property
    def t_confirmed(self) -> float | None:
        """When the track was confirmed [s]; None before."""
        return self._core.time_confirmed if self._core.confirmed else None

    @property
    def accepted(self) -> int:
        """Measurements fused into this track."""
        return self._core.accepted

    @property
    def rejected(self) -> int:
        """Measurements refused (gated, or their time) since the track began."""
        return self._core.rejected

    @property
    def manoeuvres(self) -> int:
        """Restarts on a new path (a deflection)."""
        return self._core.manoeuvres


def _array(value, shape: tuple[int, ...]) -> np.ndarray | None:
    """``value`` as a C-contiguous float array of ``shape``, or None (the core treats a
    missing value as none given)."""
    if value is None:
        return None
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return None
    if a.shape != shape:
        return None
    return a if a.flags.c_contiguous else np.ascontiguousarray(a)
