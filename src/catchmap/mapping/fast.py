"""The mapping's control cycle and trace as compiled C, called through CasADi buffers.

The functions come from :mod:`catchmap.mapping.codegen`; without a C compiler they run in
CasADi's virtual machine (slower). Outputs are arrays owned by these objects, overwritten
by the next call: copy what must be kept.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from catchmap.mapping.codegen import (
    build_function,
    build_trace_function,
    compile_function,
    cycle_key,
)
from catchmap.mapping.mapping import Mapping


class _Compiled:
    """A CasADi function, compiled where possible, bound to NumPy arrays for its inputs and
    outputs through a buffer (no allocation per call). ``args`` and ``results``: those
    arrays, in the function's order."""

    def __init__(self, function: ca.Function, args, results, use_compiler: bool) -> None:
        library = compile_function(function, cycle_key(function)) if use_compiler else None
        self.compiled = library is not None
        # The shared library and the function's name in it (None: CasADi's virtual machine).
        self.library, self.name = library, function.name()
        if library is not None:
            function = ca.external(function.name(), str(library))
        self._function = function  # the buffer refers to it: keep it alive
        self.args, self.results = args, results
        self._buffer, self.trigger = function.buffer()
        for k, arg in enumerate(args):
            self._buffer.set_arg(k, memoryview(arg))
        for k, res in enumerate(results):
            self._buffer.set_res(k, memoryview(res))


class FastMapping:
    """The per-cycle evaluation through a buffer, with the warm start kept inside.

    Args:
        mapping: the reference mapping whose structure and arm are compiled.
        use_compiler: False forces CasADi's virtual machine (the no-compiler fallback).

    Call :meth:`start` with the throw's corrected α and a first q_c over the mapped joints,
    then :meth:`cycle` once per vision sample. After a cycle: ``q, qd, qdd, tau`` the
    desired motion and torque over all m joints, ``q_map, qd_map`` q_c and q̇_c over the
    mapped joints (shape (3,)), and ``residual``.
    """

    def __init__(self, mapping: Mapping, use_compiler: bool = True) -> None:
        self.mapping = mapping
        spec = mapping.spec
        self.q, self.qd, self.qdd, self.tau = (np.zeros(spec.m) for _ in range(4))
        # q_c of a cycle is the next one's warm start: one array, the function's input and
        # its output (the generated code reads all of the warm start before it writes q_c,
        # which depends on all of it).
        self.q_map = self._q_warm = np.zeros(3)
        self.qd_map, self._residual = np.zeros(3), np.zeros(1)
        self._r, self._rd, self._rdd = np.zeros(3), np.zeros(3), np.zeros(3)
        self._alpha = np.zeros(spec.n_basis * spec.m)
        self._cycle = _Compiled(
            build_function(mapping),
            [self._r, self._rd, self._rdd, self._alpha, self._q_warm],
            [self.q, self.qd, self.qdd, self.tau, self.q_map, self._residual, self.qd_map],
            use_compiler,
        )
        self.compiled = self._cycle.compiled

    @property
    def residual(self) -> float:
        """|l_c(q_c) − r_o| of the last cycle [m]."""
        return float(self._residual[0])

    def start(self, alpha: np.ndarray, q_map: np.ndarray) -> None:
        """Set the throw's coefficients (K, m) and the warm start (3,) for the first cycle."""
        self._alpha[:] = np.asarray(alpha, dtype=float).reshape(-1, order="F")
        self._q_warm[:] = q_map

    def cycle(self, r: np.ndarray, rd: np.ndarray, rdd: np.ndarray) -> None:
        """One evaluation at the ball's position [m], velocity [m/s], acceleration [m/s²]."""
        self._r[:], self._rd[:], self._rdd[:] = r, rd, rdd
        self._cycle.trigger()


class FastTrace:
    """q_c and its rates over the mapped joints along a throw, compiled (learning's inner
    loop): after a call, ``q, qd, qdd``, shape (3,) each."""

    def __init__(self, mapping: Mapping, use_compiler: bool = True) -> None:
        self.args = [np.zeros(3) for _ in range(4)]
        self.q, self.qd, self.qdd, self._residual = (
            np.zeros(3),
            np.zeros(3),
            np.zeros(3),
            np.zeros(1),
        )
        self._trace = _Compiled(
            build_trace_function(mapping),
            self.args,
            [self.q, self.qd, self.qdd, self._residual],
            use_compiler,
        )

    def __call__(self, r, rd, rdd, q_warm) -> float:
        """Evaluate at one ball state from a warm start; returns the residual [m]."""
        self.args[0][:], self.args[1][:], self.args[2][:], self.args[3][:] = r, rd, rdd, q_warm
        self._trace.trigger()
        return float(self._residual[0])


class BatchDynamics:
    """The arm's inverse dynamics at ``n`` states in one compiled call (CasADi's RNEA of
    :mod:`catchmap.arm.symbolic`, mapped over ``n``): fill ``q``, ``qd``, ``qdd`` (shape
    (n, m), a state a row), call, read ``tau`` [N m], shape (n, m). Without a C compiler
    it runs in CasADi's virtual machine.

    Args:
        robot: the arm (its Pinocchio model, armature included).
        n: the states a call evaluates.
    """

    def __init__(self, robot, n: int, use_compiler: bool = True) -> None:
        from catchmap.arm.symbolic import rnea

        m = robot.nq
        q, qd, qdd = (ca.SX.sym(name, m) for name in ("q", "qd", "qdd"))
        one = ca.Function("catchmap_rnea", [q, qd, qdd], [rnea(robot.model, q, qd, qdd)])
        batch = one.map(int(n))
        inputs = batch.mx_in()
        many = ca.Function(f"catchmap_rnea_{int(n)}", inputs, batch.call(inputs))
        # CasADi's matrices are column-major (m, n): a state a column is a row here.
        self.q, self.qd, self.qdd, self.tau = (np.zeros((int(n), m)) for _ in range(4))
        self._call = _Compiled(many, [self.q, self.qd, self.qdd], [self.tau], use_compiler)
        self.compiled = self._call.compiled
        self.n = int(n)

    def __getstate__(self) -> dict:
        raise TypeError("BatchDynamics holds compiled code: build one in each process")

    def __call__(self) -> np.ndarray:
        """τ at the states filled in: ``tau``."""
        self._call.trigger()
        return self.tau
