"""Ball-state estimation from triangulated measurements: a drag-aware extended Kalman filter.

State (p, v) in the world frame; the prediction integrates the flight model of
:mod:`catchmap.ball.flight` (gravity and quadratic drag), so the reported acceleration is the
model's at the estimated velocity. Measurements arrive late (latency): the filter keeps its
state at the last exposure time and predicts forward to now for the controller. Outliers
are gated on the Mahalanobis distance; lost frames are bridged by prediction; the track is
confirmed (the motion start t0) once the velocity is known well enough.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from catchmap.ball.flight import acceleration, integrate_flight
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.control.types import BallState
from catchmap.errors import InvalidParameter
from catchmap.perception import native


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
        if (
            min(
                self.meas_sigma_m,
                self.accel_sigma,
                self.init_speed_sigma,
                self.confirm_speed_sigma,
                self.gate,
                self.lost_after_s,
                self.max_predict_s,
                self.manoeuvre_s,
            )
            <= 0
        ):
            raise InvalidParameter("estimator settings must all be positive")


# A measured ball is within this of the world origin, and no faster than this between two
# samples: [m], [m/s].
MAX_RANGE_M = 50.0
MAX_SPEED_MPS = 100.0
# A new path is fitted to no fewer measurements than this: fewer, at a slow camera, give a
# velocity too uncertain to restart on (at 250 fps three over 8 ms lost 4 of 40 catches).
MANOEUVRE_SAMPLES = 8
# What a Kalman update did (the compiled filter's codes).
_FUSED, _GATED, _NOT_FINITE = 0, 1, 2


def _plausible(p_meas) -> np.ndarray | None:
    """A finite measurement in the scene, else None (no measurement)."""
    if p_meas is None:
        return None
    p = np.asarray(p_meas, dtype=float)
    if p.shape != (3,):
        return None
    # np.isfinite and np.abs on floats: every coordinate finite and within range.
    if not all(math.isfinite(x) and abs(x) <= MAX_RANGE_M for x in p.tolist()):
        return None
    return p


class BallEstimator:
    """The extended Kalman filter of the ball's flight."""

    def __init__(
        self, config: EstimatorConfig = EstimatorConfig(), ball: BallParams = DEFAULT_BALL
    ) -> None:
        self.config, self.ball = config, ball
        self._isotropic = config.meas_sigma_m**2 * np.eye(3)
        # The compiled filter knows gravity and drag only: a spinning model runs in Python.
        self._lib = native.library() if ball.lift_coefficient == 0 else None
        # Its arrays, at addresses taken once (NumPy's address costs microseconds): the
        # state and covariance are moved into these where they are new (see _addresses).
        self._x, self._P, self._z, self._R, self._out = (
            np.empty(6),
            np.empty((6, 6)),
            np.empty(3),
            np.empty((3, 3)),
            np.empty(9),
        )
        self._x_at, self._P_at, self._z_at, self._R_at, self._out_at = (
            a.ctypes.data for a in (self._x, self._P, self._z, self._R, self._out)
        )
        self.reset()

    def reset(self) -> None:
        self.x = None  # (p, v), shape (6,)
        self.P = None
        self.t_s = None  # time the state refers to
        self.t_last_meas = None
        self.confirmed = False
        self.t_confirmed = None
        self.rejected = 0
        self.accepted = 0
        self.manoeuvres = 0  # restarts on a new path
        self._gated: list = []  # the gated measurements in a row: (t [s], p [m])

    # --- filter ----------------------------------------------------------------------------

    def _predict(self, dt: float) -> None:
        if dt <= 0:
            return
        if self._lib is not None:
            q = self.config.accel_sigma**2
            x_at, P_at = self._addresses()
            self._lib.cm_predict(x_at, P_at, dt, self.ball.drag_per_speed2, self.ball.gravity, q)
            return
        _, p, v = integrate_flight(self.x[:3], self.x[3:], dt, dt_s=dt, substeps=1, ball=self.ball)
        vel = self.x[3:]
        speed = max(np.linalg.norm(vel), 1e-9)
        da_dv = -self.ball.drag_per_speed2 * (speed * np.eye(3) + np.outer(vel, vel) / speed)
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        F[3:, 3:] += dt * da_dv
        q = self.config.accel_sigma**2
        G = np.vstack([0.5 * dt**2 * np.eye(3), dt * np.eye(3)])
        self.x = np.concatenate([p[-1], v[-1]])
        self.P = F @ self.P @ F.T + q * G @ G.T

    def update(self, t_s: float, p_meas: np.ndarray | None, cov: np.ndarray | None = None) -> bool:
        """Bring the filter to exposure time ``t_s`` and fuse a measurement (None: a lost or
        occluded frame) with its covariance ``cov`` [m²], shape (3, 3) (None, or one that
        is not a finite positive-definite 3 × 3: ``meas_sigma_m`` on every axis). Returns
        whether a measurement was accepted."""
        try:
            t_s = float(t_s)
        except (TypeError, ValueError):
            return False
        if not np.isfinite(t_s) or (self.t_s is not None and t_s <= self.t_s):
            self.rejected += 1  # a stamp that is not finite or not after the state's
            return False
        p_meas = _plausible(p_meas)
        R = None if p_meas is None else self._noise(cov)
        if self.x is None:
            if p_meas is None:
                return False
            self._start(t_s, p_meas, R)
            return True
        if p_meas is not None and self.accepted < 3 and not self._consistent(t_s, p_meas):
            # Among the first samples, one that implies an impossible speed starts the
            # track anew: either it or the one before is an outlier.
            self._start(t_s, p_meas, R)
            return True
        self._predict(t_s - self.t_s)
        self.t_s = t_s
        if p_meas is None:
            self._check_lost(t_s)
            return False
        fused = self._fuse(p_meas, R)
        if fused == _GATED:
            self.rejected += 1
            self._gated.append((t_s, p_meas, R))
            if self._new_path():
                return True
            self._check_lost(t_s)
            return False
        self._gated.clear()
        if fused == _NOT_FINITE:
            self.reset()  # never keep a state that is not finite
            return False
        self.t_last_meas = t_s
        self.accepted += 1
        if (
            not self.confirmed
            and np.sqrt(np.max(np.diag(self.P)[3:])) < self.config.confirm_speed_sigma
        ):
            self.confirmed, self.t_confirmed = True, t_s
        return True

    def _noise(self, cov) -> np.ndarray:
        """The measurement's covariance R [m²], shape (3, 3): ``cov`` where it is one
        (finite, symmetric, positive definite by its leading minors), else the bound."""
        if cov is None:
            return self._isotropic
        try:
            R = np.asarray(cov, dtype=float)
            (a, b, c), (d, e, f), (g, h, i) = R.tolist()
        except (TypeError, ValueError):
            return self._isotropic
        minor = a * e - b * d
        det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
        tol = 1e-9 * (abs(a) + abs(e) + abs(i))
        symmetric = abs(b - d) <= tol and abs(c - g) <= tol and abs(f - h) <= tol
        if symmetric and a > 0 and minor > 0 and det > 0 and math.isfinite(det + a + e + i):
            return R
        return self._isotropic

    def _fuse(self, p_meas: np.ndarray, R: np.ndarray) -> int:
        """The Kalman update with a position measurement of covariance R, gated once the
        track has more than three: ``_FUSED``, ``_GATED`` (state unchanged) or
        ``_NOT_FINITE``."""
        gate = self.config.gate if self.accepted > 3 else 0.0
        if self._lib is not None:
            self._z[:], self._R[:] = p_meas, R
            x_at, P_at = self._addresses()
            return self._lib.cm_update(x_at, P_at, self._z_at, self._R_at, gate)
        S = self.P[:3, :3] + R
        y = p_meas - self.x[:3]
        if gate > 0 and y @ np.linalg.solve(S, y) > gate:
            return _GATED
        K = np.linalg.solve(S, self.P[:3, :]).T
        self.x = self.x + K @ y
        self.P = (np.eye(6) - K[:, :3] @ np.eye(3, 6)) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        finite = np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P))
        return _FUSED if finite else _NOT_FINITE

    def _addresses(self) -> tuple[int, int]:
        """The addresses of x and P for the compiled filter, which updates them in place:
        a new state or covariance (a start, a restart) is first copied into the fixed
        buffers, and x and P are those buffers from then on."""
        if self.x is not self._x:
            self._x[:] = self.x
            self.x = self._x
        if self.P is not self._P:
            self._P[:] = self.P
            self.P = self._P
        return self._x_at, self._P_at

    def _new_path(self) -> bool:
        """Restart from the gated measurements in a row where they are a flight of their
        own (see ``manoeuvre_s``): position and velocity by least squares under gravity,
        their covariance from the fit (with the run's mean measurement covariance). Returns
        whether it restarted."""
        gated = self._gated
        if len(gated) < MANOEUVRE_SAMPLES or gated[-1][0] - gated[0][0] < self.config.manoeuvre_s:
            return False
        t = np.array([m[0] for m in gated]) - gated[-1][0]
        p = np.array([m[1] for m in gated])
        fall = 0.5 * np.outer(t**2, [0.0, 0.0, -self.ball.gravity])
        A = np.column_stack([np.ones_like(t), t])
        coef, *_ = np.linalg.lstsq(A, p - fall)
        rms = np.sqrt(np.mean((A @ coef + fall - p) ** 2))
        speed = float(np.linalg.norm(coef[1]))
        if not (rms <= 3 * self.config.meas_sigma_m and 1.0 <= speed <= MAX_SPEED_MPS):
            del gated[: len(gated) // 2]  # not one flight: outliers; keep looking
            return False
        R = np.mean([m[2] for m in gated], axis=0)
        self.x = np.concatenate([coef[0], coef[1]])
        self.P = np.kron(np.linalg.inv(A.T @ A), R)
        self.t_s = self.t_last_meas = gated[-1][0]
        self.manoeuvres += 1
        gated.clear()
        return True

    def _start(self, t_s, p, R):
        self.x = np.concatenate([p, np.zeros(3)])
        self.P = np.zeros((6, 6))
        self.P[:3, :3] = R
        self.P[3:, 3:] = self.config.init_speed_sigma**2 * np.eye(3)
        self.t_s = self.t_last_meas = t_s
        self.accepted = 1

    def _consistent(self, t_s: float, p: np.ndarray) -> bool:
        """Whether a measurement could follow the last one (speed below MAX_SPEED_MPS)."""
        speed = np.linalg.norm(p - self.x[:3]) / max(t_s - self.t_s, 1e-6)
        return bool(speed <= MAX_SPEED_MPS)

    def _check_lost(self, t_s):
        if self.t_last_meas is not None and t_s - self.t_last_meas > self.config.lost_after_s:
            self.reset()

    # --- output ----------------------------------------------------------------------------

    def state_at(self, time_s: float) -> BallState:
        """The ball's state predicted to ``time_s`` (latency compensated). Invalid until the
        track is confirmed, and for a time it cannot answer: before the state's own time
        (the filter does not keep its past) or more than ``max_predict_s`` after it."""
        nan = np.full(3, np.nan)
        if self.x is None or not self.confirmed:
            return BallState(time_s, nan, nan, nan, False)
        dt = time_s - self.t_s
        if not (-1e-9 <= dt <= self.config.max_predict_s):
            return BallState(time_s, nan, nan, nan, False)
        if dt > 0 and self._lib is not None:
            k = -self.ball.drag_per_speed2
            x_at, _ = self._addresses()
            self._lib.cm_flight(x_at, dt, 2, k, self.ball.gravity, self._out_at)
            out = self._out
            return BallState(time_s, out[:3].copy(), out[3:6].copy(), out[6:].copy())
        if dt > 0:
            _, p, v = integrate_flight(
                self.x[:3], self.x[3:], dt, dt_s=dt, substeps=2, ball=self.ball
            )
            p, v = p[-1], v[-1]
        else:
            p, v = self.x[:3], self.x[3:]
        return BallState(time_s, p.copy(), v.copy(), acceleration(v, self.ball))

    @property
    def covariance(self) -> np.ndarray | None:
        """The state covariance (p, v) at the filter's time, shape (6, 6)."""
        return None if self.P is None else self.P.copy()
