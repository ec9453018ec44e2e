"""Eq. 12's torque and its derivatives at many samples in one call, in compiled C.

Learning evaluates τ_d = M(q_d) q̈_d + H q̇_d + g(q_d) and its Jacobian at every training
sample in every iteration; one Pinocchio call per sample from Python costs more in the
loop than in the dynamics. The recursion is the symbolic one of
:mod:`catchmap.arm.symbolic` (the same numbers as Pinocchio's model, tested against it),
differentiated by CasADi, mapped over the samples and compiled once (cached like the
control cycle); without a C compiler it runs in CasADi's virtual machine.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from catchmap.arm.robot import Robot
from catchmap.arm.symbolic import rnea
from catchmap.mapping.codegen import compile_function, cycle_key


def _sample_function(robot: Robot) -> ca.Function:
    m = robot.nq
    q, qd, qdd = (ca.SX.sym(name, m) for name in ("q", "qd", "qdd"))
    tau = rnea(robot.model, q, qd, qdd)
    jac = ca.densify(ca.jacobian(tau, ca.vertcat(q, qd, qdd)))  # the buffer needs every entry
    return ca.Function("catchmap_rnea_derivatives", [q, qd, qdd], [tau, jac])


class BatchDynamics:
    """τ(q, q̇, q̈) and its partial derivatives at N samples at once.

    Args:
        robot: the arm (its model, armature included).
        use_compiler: False forces CasADi's virtual machine (the no-compiler fallback).
    """

    def __init__(self, robot: Robot, use_compiler: bool = True) -> None:
        function = _sample_function(robot)
        library = compile_function(function, cycle_key(function)) if use_compiler else None
        self.compiled = library is not None
        self._function = ca.external(function.name(), str(library)) if self.compiled else function
        self._n = -1
        self.m = robot.nq

    def _bind(self, n: int) -> None:
        """A buffer over the function mapped to n samples, bound to arrays of this object.

        CasADi's matrices are column-major, so an (m, n) argument is an (n, m) C-ordered
        array and the (m, 3 m n) Jacobian an (n, 3, m, m) one indexed [sample, wrt, joint,
        torque]."""
        m = self.m
        self._args = [np.zeros((n, m)) for _ in range(3)]
        self._tau, self._jac = np.zeros((n, m)), np.zeros((n, 3, m, m))
        self._mapped = self._function.map(n)  # the buffer refers to it: keep it alive
        self._buffer, self._trigger = self._mapped.buffer()
        for k, arg in enumerate(self._args):
            self._buffer.set_arg(k, memoryview(arg))
        self._buffer.set_res(0, memoryview(self._tau))
        self._buffer.set_res(1, memoryview(self._jac))
        self._n = n

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
        """Torques and derivatives at samples q, q̇, q̈ [rad, rad/s, rad/s²], shape (N, m).

        Returns:
            τ [N·m], shape (N, m), and the Jacobian of τ in (q, q̇, q̈), shape (N, m, 3, m):
            [sample, torque, wrt, joint], with ∂τ/∂q̈ = M(q). New arrays, owned by the caller.
        """
        if len(q) != self._n:
            self._bind(len(q))
        for arg, value in zip(self._args, (q, qd, qdd), strict=True):
            arg[...] = value
        self._trigger()
        return self._tau.copy(), self._jac.transpose(0, 3, 1, 2).copy()
