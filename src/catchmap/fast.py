"""The mapping's control cycle as CasADi-generated C, compiled at first use and cached.

The symbolic mapping is the same mathematics as :class:`catchmap.mapping.Mapping`, built
from the same Pinocchio model (``catchmap.symbolic``). Newton's method for ``l_c^{-1}`` is
unrolled a fixed number of steps from the previous cycle's solution (CasADi generates no
code for ``rootfinder``); the residual is an output, for the controller to check.

Without a C compiler the same CasADi function runs in CasADi's virtual machine (slower);
the NumPy/Pinocchio mapping remains the reference.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from catchmap.mapping import Mapping
from catchmap.symbolic import frame_position, rnea

NEWTON_STEPS = 4
_INPUTS = ("r", "rd", "rdd", "alpha", "q_warm")
_OUTPUTS = ("q", "qd", "qdd", "tau", "q_c", "residual", "qd_c")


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
    """The cycle (r, ṙ, r̈, α, q_warm) → (q_d, q̇_d, q̈_d, τ_d, q_c, residual, q̇_c) as a
    CasADi function; α enters column-major, shape (K·m,); q_c, q̇_c and q_warm over the
    mapped joints."""
    spec, model = mapping.spec, mapping.robot.model
    m, K, ie = spec.m, spec.n_basis, spec.elbow_slot
    (r, rd, rdd, q_warm), (q, qdF, qddF, residual), qF, v = _solve_parts(mapping, newton_steps)
    alpha = ca.reshape(ca.SX.sym("alpha", K * m), K, m)

    offset = np.array(spec.center, dtype=float)
    offset[ie] = spec.q_alpha
    x = (qF - offset) / np.asarray(spec.scale, dtype=float)
    powers = np.array(spec.exponents)
    powers[:, ie] += 2
    phi = ca.vertcat(*[x[0] ** int(p[0]) * x[1] ** int(p[1]) * x[2] ** int(p[2]) for p in powers])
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


def cache_dir() -> Path:
    """Where compiled cycles are kept: $CATCHMAP_CACHE, else $XDG_CACHE_HOME/catchmap."""
    if "CATCHMAP_CACHE" in os.environ:
        return Path(os.environ["CATCHMAP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "catchmap"


def cycle_key(function: ca.Function) -> str:
    """Cache key: a hash of the serialized function, which holds every number of the arm
    and the mapping's structure, and of CasADi's version."""
    text = function.serialize() + ca.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def compile_function(function: ca.Function, key: str) -> Path | None:
    """The shared library of ``function`` in the cache, compiled if missing; None without gcc."""
    compiler = shutil.which(os.environ.get("CC", "gcc"))
    if compiler is None:
        return None
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    library = folder / f"{function.name()}_{key}.so"
    if library.exists():
        return library
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        source = Path(tmp) / f"{function.name()}_{key}.c"
        gen = ca.CodeGenerator(source.name, {"with_header": False})
        gen.add(function)
        gen.generate(str(Path(tmp)) + os.sep)
        built = Path(tmp) / library.name
        result = subprocess.run(
            [compiler, "-O2", "-shared", "-fPIC", "-o", str(built), str(source), "-lm"],
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            return None
        os.replace(built, library)  # atomic: parallel workers never load half a library
    return library


class FastMapping:
    """The per-cycle evaluation through a buffer, with the warm start kept inside.

    Args:
        mapping: the reference mapping whose structure and arm are compiled.
        use_compiler: False forces CasADi's virtual machine (the no-compiler fallback).

    Call :meth:`start` with the throw's corrected α and a first q_c, then :meth:`cycle`
    once per vision sample; its outputs are arrays owned by this object, overwritten by the
    next call (copy what must be kept).
    """

    def __init__(self, mapping: Mapping, use_compiler: bool = True) -> None:
        self.mapping = mapping
        function = build_function(mapping)
        library = compile_function(function, cycle_key(function)) if use_compiler else None
        self.compiled = library is not None
        if library is not None:
            function = ca.external(function.name(), str(library))
        self._function = function  # the buffer refers to it: keep it alive
        spec = mapping.spec
        self._args = [
            np.zeros(3),
            np.zeros(3),
            np.zeros(3),
            np.zeros(spec.n_basis * spec.m),
            np.zeros(3),
        ]
        self.q, self.qd, self.qdd, self.tau = (np.zeros(spec.m) for _ in range(4))
        self.q_c, self.qd_c = np.zeros(3), np.zeros(3)
        self._residual = np.zeros(1)
        self._res = [self.q, self.qd, self.qdd, self.tau, self.q_c, self._residual, self.qd_c]
        self._buffer, self._trigger = function.buffer()
        for k, arg in enumerate(self._args):
            self._buffer.set_arg(k, memoryview(arg))
        for k, res in enumerate(self._res):
            self._buffer.set_res(k, memoryview(res))

    @property
    def residual(self) -> float:
        """|l_c(q_c) − r_o| of the last cycle [m]."""
        return float(self._residual[0])

    def start(self, alpha: np.ndarray, q_c_mapped: np.ndarray) -> None:
        """Set the throw's coefficients (K, m) and the warm start (3,) for the first cycle."""
        self._args[3][:] = np.asarray(alpha, dtype=float).reshape(-1, order="F")
        self._args[4][:] = q_c_mapped

    def cycle(self, r: np.ndarray, rd: np.ndarray, rdd: np.ndarray) -> None:
        """One evaluation; results in ``q, qd, qdd, tau, q_c, qd_c`` and ``residual``."""
        self._args[0][:] = r
        self._args[1][:] = rd
        self._args[2][:] = rdd
        self._trigger()
        self._args[4][:] = self.q_c


class FastTrace:
    """q_c and its rates along a throw, compiled (the learning's inner loop)."""

    def __init__(self, mapping: Mapping, use_compiler: bool = True) -> None:
        function = build_trace_function(mapping)
        library = compile_function(function, cycle_key(function)) if use_compiler else None
        if library is not None:
            function = ca.external(function.name(), str(library))
        self._function = function
        self.args = [np.zeros(3) for _ in range(4)]
        self.q, self.qd, self.qdd, self._residual = (
            np.zeros(3),
            np.zeros(3),
            np.zeros(3),
            np.zeros(1),
        )
        self._buffer, self._trigger = function.buffer()
        for k, arg in enumerate(self.args):
            self._buffer.set_arg(k, memoryview(arg))
        for k, res in enumerate((self.q, self.qd, self.qdd, self._residual)):
            self._buffer.set_res(k, memoryview(res))

    def __call__(self, r, rd, rdd, q_warm) -> float:
        """Evaluate at one ball state from a warm start; returns the residual [m]."""
        self.args[0][:], self.args[1][:], self.args[2][:], self.args[3][:] = r, rd, rdd, q_warm
        self._trigger()
        return float(self._residual[0])
