"""q_c along a whole throw up to the catch, and what the catch requires of the arm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchmap import linalg
from catchmap.ball.flight import FlightStates
from catchmap.errors import UnreachableThrow
from catchmap.mapping.mapping import Mapping


@dataclass(frozen=True)
class Trace:
    """q_c = l_c^{-1}(r_o) along one throw, from the motion start to the catch.

    Attributes:
        name: the throw's label.
        t_s: sample times [s], shape (n,); the last sample is the first with s >= 0.
        q_map, qd_map, qdd_map: q_c over the mapped joints and its time derivatives,
            shape (n, 3) each.
        t_catch_s: when s crosses 0 (interpolated) [s].
        r_catch, v_catch: ball position [m] and velocity [m/s] at the catch, shape (3,).
        qd_catch: joint speed the catch requires, J_c^-1 ṙ_o at the crossing [rad/s],
            over all m joints (independent of α).
        monotonic: whether s rose monotonically (the right branch of l_c^-1).
    """

    name: str
    t_s: np.ndarray
    q_map: np.ndarray
    qd_map: np.ndarray
    qdd_map: np.ndarray
    t_catch_s: float
    r_catch: np.ndarray
    v_catch: np.ndarray
    qd_catch: np.ndarray
    monotonic: bool


def trace_throw(mapping: Mapping, states: FlightStates, name: str = "", fast=None) -> Trace:
    """Solve q_c along a throw until the ball crosses the catching surface.

    The first sample is solved by continuation from the catching surface, each next one by
    Newton from the previous solution (with ``fast``, a :class:`catchmap.mapping.fast.FastTrace`
    of the same mapping, in compiled code; a residual above 1e-9 m falls back to the
    reference).

    Raises:
        UnreachableThrow: the ball never reaches the catching surface.
    """
    q_map, qd_map, qdd_map = _solve_along(mapping, states, name, fast, rates=True)
    n = len(q_map)
    t_catch, r_catch, v_catch, qd_catch, monotonic = _crossing(mapping, states, q_map)
    return Trace(
        name,
        states.t_s[:n].copy(),
        q_map,
        qd_map,
        qdd_map,
        t_catch,
        r_catch,
        v_catch,
        qd_catch,
        monotonic,
    )


def _solve_along(mapping: Mapping, states: FlightStates, name: str, fast, rates: bool):
    """q_c (and with ``rates`` q̇_c, q̈_c) at each sample up to the first with s >= 0,
    shape (n, 3) each."""
    ie = mapping.spec.elbow_slot
    q_warm = None
    qs, qds, qdds = [], [], []
    for k in range(len(states.t_s)):
        if (
            fast is not None
            and q_warm is not None
            and fast(states.p[k], states.v[k], states.a[k], q_warm) <= 1e-9
        ):
            q, qd, qdd = fast.q.copy(), fast.qd.copy(), fast.qdd.copy()
        else:
            q, _ = mapping.solve(states.p[k], q_warm)
            if rates:
                J = mapping.kin.jacobian(q)
                qd = linalg.solve(J, states.v[k])
                qdd = linalg.solve(J, states.a[k] - mapping.kin.jdot_qdot(q, qd))
        qs.append(q)
        if rates:
            qds.append(qd), qdds.append(qdd)
        q_warm = q
        if q[ie] >= mapping.spec.q_alpha:
            break
    else:
        raise UnreachableThrow(
            f"throw {name!r}: the ball never reaches the catching surface (s stays below 0)"
        )
    if len(qs) < 2:
        raise UnreachableThrow(f"throw {name!r} starts on or inside the catching surface")
    return np.array(qs), np.array(qds), np.array(qdds)


def _crossing(mapping: Mapping, states: FlightStates, q_map: np.ndarray):
    """Where s crosses 0 between the last two samples of ``q_map``: (t_catch [s], r_catch
    [m], v_catch [m/s], the joint speed the catch requires [rad/s] over all m joints,
    whether s rose monotonically)."""
    n = len(q_map)
    s = q_map[:, mapping.spec.elbow_slot] - mapping.spec.q_alpha
    u = -s[-2] / (s[-1] - s[-2])
    t_catch = float(states.t_s[n - 2] + u * (states.t_s[n - 1] - states.t_s[n - 2]))
    r_catch = states.p[n - 2] + u * (states.p[n - 1] - states.p[n - 2])
    v_catch = states.v[n - 2] + u * (states.v[n - 1] - states.v[n - 2])
    q_c_catch, _ = mapping.solve(r_catch, q_map[-1])
    qd_catch = mapping.full(linalg.solve(mapping.kin.jacobian(q_c_catch), v_catch), nominal=False)
    return t_catch, r_catch, v_catch, qd_catch, bool(np.all(np.diff(s) > 0))


@dataclass(frozen=True)
class Feasibility:
    """Whether the arm can velocity-match a throw at all (DESIGN §1).

    At the catch the mapping equals inverse kinematics, so the joint velocity there is
    J_c^-1 ṙ_o whatever α is: no learning can lower it.

    Attributes:
        qd_catch: joint velocity the catch requires [rad/s], shape (m,).
        ratio: |qd_catch| / ω_max per joint [-], shape (m,).
        feasible: every ratio <= 1.
        t_catch_s, r_catch: when and where the ball crosses the catching surface.
    """

    qd_catch: np.ndarray
    ratio: np.ndarray
    feasible: bool
    t_catch_s: float
    r_catch: np.ndarray

    def line(self) -> str:
        """One line for reports."""
        verdict = "feasible" if self.feasible else "NOT feasible for any mapping"
        speeds = ", ".join(f"{v:.1f}" for v in np.abs(self.qd_catch))
        ratios = ", ".join(f"{r:.2f}" for r in self.ratio)
        return f"catch needs |q̇| = ({speeds}) rad/s = ({ratios}) of the speed limits: {verdict}"


def catch_feasibility(
    mapping: Mapping, states: FlightStates, name: str = "", fast=None
) -> Feasibility:
    """The joint velocity a throw's catch requires, against the arm's velocity limits.

    Only q_c is solved along the flight (the same solves as :func:`trace_throw`, whose
    rates the crossing does not need; with ``fast``, a :class:`catchmap.mapping.fast.FastTrace`
    of the same mapping, in compiled code, as there)."""
    q_map, _, _ = _solve_along(mapping, states, name, fast, rates=False)
    t_catch, r_catch, _, qd_catch, _ = _crossing(mapping, states, q_map)
    ratio = np.abs(qd_catch) / mapping.robot.qd_max
    return Feasibility(qd_catch, ratio, bool(np.all(ratio <= 1.0)), t_catch, r_catch)
