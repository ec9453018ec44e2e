"""Experiment (issue 14): a start correction bounded by the torque limits, against the
Euclidean one, on the same throws.

At the motion start the ball's measured state (p, v, a) is extrapolated at constant
acceleration until it crosses the catching surface (the nominal flight; used only to
choose α, the mapping still reads the measured ball every cycle), and q_c is traced along
it in generated C (:class:`catchmap.mapping.fast.FastTrace`, every 2 ms). α is the
Euclidean correction α_c plus N Z, N an orthonormal basis of the null space of the start
continuity (so the start stays continuous, and α_c − α* ⟂ N Z: the objective ‖Z‖² is the
distance to the α the controller starts from). Where eq. 12's torque along the nominal
flight stays within ``margin`` of every limit, α = α_c (no change); else

    minimize ½‖Z‖² + ρ Σ σ_j   s.t.  |τ_j(s; Z)| / τ_max,j ≤ margin + σ_j,  σ ≥ 0

over the samples s from ``--from-fraction`` of the flight on, the torque linearized in Z
(:class:`catchmap.learning.dynamics.BatchDynamics`) and the QP solved again at the new
point (SQP, 6 iterations; DAQP through CasADi). With ρ large the slack measures how far
beyond the limits the best α must still go.

    python scripts/experiments/start_bounded.py --families late --n 40 --vision ideal
    python scripts/experiments/start_bounded.py --throws real/placed --vision ideal

Measured (2026-12-15, commit ffe01c6, ideal vision, seed 777, ρ = 1e7, margin 0.95):

- ``late``, 40 throws: Euclidean 19 caught (declined 19, dropped 2); bounded over the
  whole flight 7 (declined 27, bounced and recaught 5, dropped 1); bounded over its last
  half (``--from-fraction 0.5``) 5 (declined 34, dropped 1). A first version that kept the
  last SQP iterate rather than the one of the lowest peak caught 15 and 16: the lower the
  nominal peak, the fewer caught.
- the 12 real flights: 8 and 8. The declined flight of the six-throw session
  (``flight02``, 112 ms of nominal flight) asks 2.76× J2's limit with the Euclidean
  correction and at least 2.16× with any α of this basis (the minimax, reached at the start
  and at the catch at once); flight06 (7 ms left) 203× either way.
- Where the bound acts, the nominal peak falls (late: 5.7× → 2.2×, 8.5× → 3.8×, ...), and
  along the true flight the mapping asks what the nominal flight said (the same to 0.01×
  until the ball meets the hand, checked on three throws). What it costs is α: max |α| 490–
  2,500 against the Euclidean correction's 82–330 (α*'s own 89), the hand's path between
  the start and the catch bent far from the learned one, and the catches it makes are
  fewer. The Euclidean correction's demand peaks at the start and again at the catch; the
  arm, saturated at the start, recovers in between.
- Its cost: 4–24 ms at the first cycle (Python; the trace alone ~1 µs a sample).

It is not used: the controller keeps the Euclidean correction.
"""

from __future__ import annotations

import argparse
import collections

import casadi as ca
import numpy as np

import catchmap.control.direct as direct
from catchmap.ball.flight import FlightStates
from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw_file import read_throws
from catchmap.errors import MappingError, UnreachableThrow
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.learning.dynamics import BatchDynamics
from catchmap.learning.problem import prepare
from catchmap.mapping.fast import FastTrace
from catchmap.mapping.trace import trace_throw


class BoundedStart:
    """The bounded correction for one mapping (see the module's docstring)."""

    def __init__(self, mapping, from_fraction=0.0, dt_s=2e-3, horizon_s=1.5, margin=0.95):
        self.mapping, self.from_fraction, self.dt_s = mapping, from_fraction, dt_s
        self.n_max, self.margin, self.penalty, self.iterations = (
            int(horizon_s / dt_s),
            margin,
            1e7,
            6,
        )
        self.trace, self.dynamics = FastTrace(mapping), BatchDynamics(mapping.robot)

    def nominal(self, ball):
        """The mapping's terms along p + v t + a t²/2 up to the catching surface (q_c traced
        by :func:`catchmap.mapping.trace.trace_throw`, the monomials and their rates by
        :func:`catchmap.learning.problem.prepare`), or None where it does not get there."""
        t = np.arange(self.n_max)[:, None] * self.dt_s
        p, v, a = (np.asarray(x, dtype=float) for x in (ball.p, ball.v, ball.a))
        states = FlightStates(t[:, 0], p + v * t + 0.5 * a * t * t, v + a * t, a + 0 * t)
        try:
            return prepare(self.mapping, trace_throw(self.mapping, states, fast=self.trace))
        except (MappingError, UnreachableThrow):
            return None

    def __call__(self, alpha_c, ball):
        data = self.nominal(ball)
        if data is None:
            return alpha_c
        base, phis = (data.q_c, data.qd_c, data.qdd_c), (data.phi, data.phi_d, data.phi_dd)
        null = np.linalg.svd(np.vstack([phis[0][0], phis[1][0]]))[2][2:].T  # (K, K-2)
        terms = [p @ null for p in phis]
        tau_max = self.mapping.robot.tau_max
        k0 = int(self.from_fraction * len(data.phi))
        Z = np.zeros((null.shape[1], alpha_c.shape[1]))

        def torque(Z):
            A = alpha_c + null @ Z
            return self.dynamics(*(b + p @ A for b, p in zip(base, phis, strict=True)))

        tau, jac = torque(Z)
        best = (np.max(np.abs(tau[k0:]) / tau_max), Z)
        if best[0] <= self.margin:
            return alpha_c
        for _ in range(self.iterations):  # SQP; the iterate of the lowest peak is kept
            Z = self._qp(tau[k0:], jac[k0:], [t[k0:] for t in terms], Z)
            if Z is None:
                break
            tau, jac = torque(Z)
            best = min(best, (np.max(np.abs(tau[k0:]) / tau_max), Z), key=lambda b: b[0])
        return alpha_c if best[1] is None or not np.any(best[1]) else alpha_c + null @ best[1]

    def _qp(self, tau, jac, terms, Z):
        """The SQP step's QP at Z: the new Z, or None if DAQP fails."""
        n, m, nz = len(tau), tau.shape[1], Z.shape[0]
        nv, tau_max = nz * m, self.mapping.robot.tau_max
        G = np.zeros((n, m, nv))  # ∂(τ/τ_max)/∂vec(Z), joint j's column in block j
        for j in range(m):
            G[:, :, j * nz : (j + 1) * nz] = sum(
                jac[:, :, w, j][:, :, None] * terms[w][:, None, :] for w in range(3)
            )
        G /= tau_max[None, :, None]
        offset = (tau / tau_max - G @ Z.T.ravel()).ravel()
        rows = G.reshape(n * m, nv)
        slack = np.zeros((n * m, m))
        slack[np.arange(n * m), np.tile(np.arange(m), n)] = 1.0
        A = np.vstack([np.hstack([rows, -slack]), np.hstack([rows, slack])])
        upper = np.r_[self.margin - offset, np.full(n * m, np.inf)]
        lower = np.r_[np.full(n * m, -np.inf), -self.margin - offset]
        H = np.diag(np.r_[np.ones(nv), np.full(m, 1e-4)])
        g = np.r_[np.zeros(nv), np.full(m, self.penalty)]
        sparsity = {"h": ca.Sparsity.dense(nv + m, nv + m), "a": ca.Sparsity.dense(*A.shape)}
        solver = ca.conic("start_bound", "daqp", sparsity, {"error_on_fail": False})
        lbx = np.r_[np.full(nv, -np.inf), np.zeros(m)]
        sol = solver(h=H, g=g, a=A, lba=lower, uba=upper, lbx=lbx, ubx=np.inf)
        if not solver.stats()["success"]:
            return None
        return np.asarray(sol["x"]).ravel()[:nv].reshape(m, nz).T


def bounded_start(from_fraction):
    """A drop-in for ``CatchController._start`` that bounds the corrected α."""
    euclidean = direct.CatchController._start

    def _start(self, time_s, ball, q, qd):
        euclidean(self, time_s, ball, q, qd)
        if self.phase != "track":
            return
        if getattr(self, "_bounded", None) is None:
            self._bounded = BoundedStart(self.mapping, from_fraction)
        alpha = self._bounded(self.alpha, ball)
        if alpha is not self.alpha:
            self.alpha = alpha
            if self.fast is not None:
                self.fast.start(alpha, self._q_warm)

    return _start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", default="late")
    parser.add_argument("--throws", help="a folder of throw files, run as family 'files'")
    parser.add_argument("--n", type=int, default=40)
    parser.add_argument("--seed", type=int, default=777)
    parser.add_argument("--vision", default="ideal")
    parser.add_argument("--from-fraction", type=float, default=0.0)
    args = parser.parse_args()
    euclidean = direct.CatchController._start
    families = args.families.split(",") if args.families else []
    for family in families + (["files"] if args.throws else []):
        if family == "files":
            throws = read_throws(args.throws)
        else:
            throws = generate_throws(args.n, seed=args.seed, scenario=family)
        for name, start in (
            ("euclidean", euclidean),
            ("bounded", bounded_start(args.from_fraction)),
        ):
            direct.CatchController._start = start
            try:
                rig = build_rig(vision=args.vision)
                records = [run_throw(t, rig) for t in throws]
            finally:
                direct.CatchController._start = euclidean
            misses = collections.Counter(r.reason for r in records if not r.success)
            caught = sum(r.success for r in records)
            print(
                f"{family:8s} {name:9s} {caught}/{len(records)}; misses {dict(misses)}", flush=True
            )


if __name__ == "__main__":
    main()
