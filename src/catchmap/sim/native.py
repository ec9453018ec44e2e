"""A simulation step compiled (``step.c``): the arm's torque envelope, the fingers and the
free ball's forces in one call before ``mj_step``, the ball's contacts in one after it
(``mj_step`` itself through MuJoCo's bindings, which raise its fatal errors).

:class:`NativeStep` is built by :class:`catchmap.sim.simulation.Simulation` where it can
be: a C compiler, MuJoCo's headers and library in its wheel, and NumPy's own OpenBLAS
``ddot`` (the drag's |v|² must be the dot product ``v.dot(v)`` computes, whose rounding
depends on the BLAS kernel). Each is checked; where one is missing, or
``CATCHMAP_NATIVE_SIM=0``, the Python step, which is the reference, runs instead.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os

import mujoco
import numpy as np

from catchmap.native import load_packaged, mujoco_link

# -ffp-contract=off: no fused multiply-adds, so the C rounds as the Python step does.
FLAGS = ("-O2", "-ffp-contract=off")
_P, _I = ctypes.c_void_p, ctypes.c_int
_SIGNATURES = {
    "cm_sim_before": (None, [_P, _P, _P]),
    "cm_sim_contacts": (_I, [_P, _P, _P, _I]),
    "cm_sim_settings_size": (_I, []),
}

# The settings' layout (step.c's enum).
ARM_ACT, ARM_DOF, GAIN, QD_MAX, TAU_MAX, FINGER_ACT = 0, 4, 8, 12, 16, 20
BALL_BODY, BALL_DOF, BALL_GEOM, DRAG, MAGNUS, LIFT = 26, 27, 28, 29, 30, 31
GUST, GUST_FROM, GUST_UNTIL, FINGERS_GIVEN, TAU, FINGERS, SIZE = 32, 35, 36, 37, 38, 42, 48
MAX_CONTACTS = 32


@functools.cache
def library() -> ctypes.CDLL | None:
    """``step.c`` compiled (against MuJoCo's headers: it reads and writes mjData), or None
    (no compiler, no headers, its settings' layout not this module's, or
    ``CATCHMAP_NATIVE_SIM=0``)."""
    link = mujoco_link()
    if link is None:
        return None
    flags, source = (*FLAGS, *link[0]), ("step.c",)
    lib = load_packaged(
        "catchmap_sim_step", "catchmap.sim", source, "CATCHMAP_NATIVE_SIM", _SIGNATURES, flags
    )
    return lib if lib is not None and lib.cm_sim_settings_size() == SIZE else None


@functools.cache
def numpy_ddot() -> int | None:
    """The address of the ``cblas_ddot`` that ``v.dot(v)`` calls (NumPy's bundled
    OpenBLAS), or None where it is not found or does not reproduce ``v.dot(v)`` bit for bit
    on test vectors."""
    folder = os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs")
    for path in sorted(glob.glob(os.path.join(folder, "libscipy_openblas*.so"))):
        lib = ctypes.CDLL(path)
        for name in ("scipy_cblas_ddot64_", "scipy_cblas_ddot", "cblas_ddot64_"):
            function = getattr(lib, name, None)
            if function is not None and _reproduces_dot(function):
                return ctypes.cast(function, ctypes.c_void_p).value
    return None


def _reproduces_dot(function) -> bool:
    """Whether ``function`` gives ``v.dot(v)`` bit for bit on 2,000 vectors of 3."""
    function.restype = ctypes.c_double
    function.argtypes = [ctypes.c_int64, _P, ctypes.c_int64, _P, ctypes.c_int64]
    vectors = np.random.default_rng(0).normal(scale=10.0, size=(2000, 3))
    return all(function(3, v.ctypes.data, 1, v.ctypes.data, 1) == v.dot(v) for v in vectors)


class NativeStep:
    """The compiled step's work bound to one simulation's data.

    Args:
        sim: the :class:`catchmap.sim.simulation.Simulation` (its scene's indices and the
            arm's envelope; only its model and data are kept).
        lib, ddot: :func:`library` and :func:`numpy_ddot`.
        max_contacts: the most contacts of the ball the C writes back; where it touches
            more, the step returns None and the caller scans them itself.

    The buffers the C reads and writes are bound to its calls once and private to this
    object, which keeps them alive.
    """

    def __init__(self, sim, lib, ddot: int, max_contacts: int = MAX_CONTACTS) -> None:
        index, s = sim.index, np.zeros(SIZE)
        s[ARM_ACT : ARM_ACT + 4] = np.asarray(index.arm_act)
        s[ARM_DOF : ARM_DOF + 4] = np.asarray(index.arm_dof)
        s[GAIN : GAIN + 4], s[QD_MAX : QD_MAX + 4], s[TAU_MAX : TAU_MAX + 4] = sim._envelope
        s[FINGER_ACT : FINGER_ACT + 6] = np.asarray(index.finger_act)
        s[BALL_BODY], s[BALL_DOF], s[BALL_GEOM] = index.ball_body, index.ball_dof, index.ball_geom
        # The buffer the C writes the ball's contacts into: bound to the call once, kept
        # alive (and not replaceable) with this object.
        self._settings, self._contacts = s, np.zeros(max_contacts, dtype=np.int32)
        self._tau, self._fingers = s[TAU : TAU + 4], s[FINGERS : FINGERS + 6]
        self._model, self._data = sim.model, sim.data
        self._before = functools.partial(lib.cm_sim_before, s.ctypes.data, ddot, sim.data._address)
        self._after = functools.partial(
            lib.cm_sim_contacts,
            s.ctypes.data,
            sim.data._address,
            self._contacts.ctypes.data,
            max_contacts,
        )

    def throw(self, ball, drag_force: float, magnus_force: float, gust) -> None:
        """This throw's ball forces: −m k, m k_M (see ``Simulation``), and its gust (None:
        none) as ``Gust.active`` bounds it and the force ``m a`` the Python step adds."""
        s = self._settings
        s[DRAG], s[MAGNUS], s[LIFT] = drag_force, magnus_force, float(ball.lift_coefficient > 0)
        s[GUST : GUST + 3] = 0.0 if gust is None else ball.mass * np.asarray(gust.accel)
        s[GUST_FROM] = np.inf if gust is None else gust.t_s - 1e-9
        s[GUST_UNTIL] = -np.inf if gust is None else gust.t_s + gust.duration_s - 1e-9

    def step(self, tau_arm, q_fingers) -> list[int] | None:
        """One step (``mj_step`` raises what it raises); returns the geoms the ball touches
        after it, or None where they are more than the buffer holds (scan them then)."""
        if type(tau_arm) is np.ndarray and tau_arm.shape == (4,):
            self._tau[:] = tau_arm  # as np.asarray(tau_arm, dtype=float) would give it
        else:
            self._tau[:] = np.asarray(tau_arm, dtype=float).reshape(4)
        given = q_fingers is not None
        if given:
            self._fingers[:] = q_fingers
        self._settings[FINGERS_GIVEN] = given
        self._before()
        mujoco.mj_step(self._model, self._data)
        count = self._after()
        if count == 0:
            return []
        return self._contacts[:count].tolist() if count <= len(self._contacts) else None

    def __reduce__(self):
        raise TypeError("a NativeStep holds its simulation's C pointers: build a new one")
