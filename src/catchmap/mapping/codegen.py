"""The mapping's control cycle as CasADi expressions, generated as C, compiled and cached.

The symbolic mapping is the same mathematics as :class:`catchmap.mapping.mapping.Mapping`, built
from the same Pinocchio model (``catchmap.arm.symbolic``). Newton's method for ``l_c^{-1}`` is
unrolled a fixed number of steps from the previous cycle's solution (CasADi generates no
code for ``rootfinder``); the residual is an output, for the controller to check.

Without a C compiler the same CasADi function runs in CasADi's virtual machine (slower);
the NumPy/Pinocchio mapping remains the reference.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import casadi as ca
import numpy as np

from catchmap.arm.symbolic import frame_position, rnea
from catchmap.mapping.mapping import Mapping
from catchmap.native import cached_library

NEWTON_STEPS = 4
_INPUTS = ("r", "rd", "rdd", "alpha", "q_warm")
_OUTPUTS = ("q", "qd", "qdd", "tau", "q_map", "residual", "qd_map")


def _solve_parts(mapping: Mapping, newton_steps: int):
    """Symbolic q_c (unrolled Newton from a warm start) and its time derivatives."""
    spec, model = mapping.spec, mapping.robot.model
    ie = spec.elbow_slot
    qF = ca.SX.sym("qF", 3)
    q_elbow = ca.SX.sym("q_elbow")
    q_tilde = _full(
        spec, ca.vertcat(*[qF[k] if k != ie else q_elbow for k in range(3)]), spec.q_nominal
    )
    l_expr = frame_position(model, mapping.robot.catch_frame, q_tilde)
    dl_delbow = ca.jacobian(l_expr, q_elbow)
    s = qF[ie] - spec.q_alpha
    l_c = (
        ca.substitute(l_expr, q_elbow, spec.q_alpha)
        + ca.substitute(dl_delbow, q_elbow, spec.q_alpha) * s
    )
    J_c = ca.jacobian(l_c, qF)
    lc_fun = ca.Function("lc", [qF], [l_c, J_c])

    r, rd, rdd = ca.SX.sym("r", 3), ca.SX.sym("rd", 3), ca.SX.sym("rdd", 3)
    q_warm = ca.SX.sym("q_warm", 3)
    q = q_warm
    for _ in range(newton_steps):
        lc_q, J_q = lc_fun(q)
        q = q - ca.solve(J_q, lc_q - r)
    lc_q, J_q = lc_fun(q)
    residual = ca.norm_2(lc_q - r)
    v = ca.SX.sym("v", 3)
    jdot_v = ca.substitute(ca.jacobian(J_c @ v, qF) @ v, qF, q)
    qdF = ca.solve(J_q, rd)
    qddF = ca.solve(J_q, rdd - ca.substitute(jdot_v, v, qdF))
    return (r, rd, rdd, q_warm), (q, qdF, qddF, residual), qF, v


def _full(spec, q_map, values):
    mapped = list(spec.mapped)
    return ca.vertcat(
        *[q_map[mapped.index(j)] if j in mapped else values[j] for j in range(spec.m)]
    )


def build_trace_function(mapping: Mapping, newton_steps: int = NEWTON_STEPS) -> ca.Function:
    """(r, ṙ, r̈, q_warm) → (q_c, q̇_c, q̈_c, residual) over the mapped joints."""
    inputs, outputs, _, _ = _solve_parts(mapping, newton_steps)
    return ca.Function("catchmap_trace", list(inputs), list(outputs))


def build_function(mapping: Mapping, newton_steps: int = NEWTON_STEPS) -> ca.Function:
    """The cycle (r, ṙ, r̈, α, q_warm) → (q_d, q̇_d, q̈_d, τ_d, q_map, residual, q̇_map) as a
    CasADi function; α enters column-major, shape (K·m,); q_map, q̇_map and q_warm: q_c over the
    mapped joints."""
    spec, model = mapping.spec, mapping.robot.model
    m, K = spec.m, spec.n_basis
    (r, rd, rdd, q_warm), (q, qdF, qddF, residual), qF, v = _solve_parts(mapping, newton_steps)
    alpha = ca.reshape(ca.SX.sym("alpha", K * m), K, m)

    x = (qF - spec.offset) / np.asarray(spec.scale, dtype=float)
    phi = ca.vertcat(
        *[x[0] ** int(p[0]) * x[1] ** int(p[1]) * x[2] ** int(p[2]) for p in spec.powers]
    )
    b = alpha.T @ phi  # (m, 1)
    B = ca.jacobian(b, qF)  # (m, 3)
    Bdot_v = ca.jacobian(B @ v, qF) @ v
    b_q = ca.substitute(b, qF, q)
    B_q = ca.substitute(B, qF, q)
    Bdot_q = ca.substitute(ca.substitute(Bdot_v, qF, q), v, qdF)

    zeros = [0.0] * m
    q_d = _full(spec, q, spec.q_nominal) + b_q
    qd_d = _full(spec, qdF, zeros) + B_q @ qdF
    qdd_d = _full(spec, qddF, zeros) + B_q @ qddF + Bdot_q
    tau = rnea(model, q_d, qd_d, qdd_d)
    return ca.Function(
        "catchmap_cycle",
        [r, rd, rdd, ca.vec(alpha), q_warm],
        [q_d, qd_d, qdd_d, tau, q, residual, qdF],
        list(_INPUTS),
        list(_OUTPUTS),
    )


def cycle_key(function: ca.Function) -> str:
    """Cache key: a hash of the serialized function, which holds every number of the arm
    and the mapping's structure, and of CasADi's version."""
    text = function.serialize() + ca.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def compile_function(function: ca.Function, key: str) -> Path | None:
    """The shared library of ``function`` in the cache, compiled if missing; None without gcc."""

    def generate(source: Path) -> None:
        gen = ca.CodeGenerator(source.name, {"with_header": False})
        gen.add(function)
        gen.generate(str(source.parent) + os.sep)

    return cached_library(f"{function.name()}_{key}", generate)
