"""The direct controller's cycles compiled where they are only arithmetic (``compiled.c``).

Two pieces of :class:`catchmap.control.direct.CatchController`'s cycle run in C:

- :meth:`CompiledCycles.servo`: the servo on a reference the limit shield passes unchanged
  (tracking, following, braking, resting: every cycle whose reference it lets through): its
  first test and the computed-torque + PD law in one call.
- :meth:`CompiledCycles.hold`: a whole cycle at rest, most of a caught throw's cycles (the
  arm holds the ball half a second at measured rest before the throw ends), where it is only
  gravity compensation plus PD on the rest pose: the guard has not faulted, the joint state
  is four floats each that the guard accepts, the shield holds no joint back and passes the
  rest pose with the measured arm able to stop inside its limits, the fingers have settled.

The feed-forward torque comes from Pinocchio as in the Python cycle (gravity at rest); the C
makes the checks and the arithmetic in NumPy's order, so commands are the same bit for bit
(tests). Where a condition fails it says so and the Python, which is the reference, runs
instead; nothing has changed by then. ``CATCHMAP_NATIVE_CONTROL=0``: the Python always.
"""

from __future__ import annotations

import ctypes
import functools
import os
from importlib import resources

import numpy as np

from catchmap.control.guard import MAX_JOINT_ANGLE_RAD, MAX_JOINT_SPEED_RAD_S
from catchmap.control.servo import Reference
from catchmap.control.types import Command, JointState
from catchmap.native import load_compiled

FLAGS = ("-O2", "-ffp-contract=off")  # no fused multiply-adds: NumPy's rounding
_P = ctypes.c_void_p
_SIGNATURES = {
    "cm_hold": (ctypes.c_int, [_P, _P, _P]),
    "cm_servo_passing": (ctypes.c_int, [_P, _P, _P]),
    "cm_control_settings_size": (ctypes.c_int, []),
}
# The settings' layout (compiled.c's enum).
HOLD_Q, KP, KD, TAU_MAX, REF_DECEL, REF_LOW, REF_HIGH = 0, 4, 8, 12, 16, 20, 24
ARM_DECEL, ARM_LOW, ARM_HIGH, QD_MAX, FINGERS, FINGER_LOW, FINGER_HIGH = 28, 32, 36, 40, 44, 50, 56
MAX_ANGLE, MAX_SPEED, SIZE = 62, 63, 64
_FLOAT = np.dtype(float)


@functools.cache
def library() -> ctypes.CDLL | None:
    """``compiled.c`` compiled, or None (no compiler, its layout not this module's, or
    ``CATCHMAP_NATIVE_CONTROL=0``)."""
    if os.environ.get("CATCHMAP_NATIVE_CONTROL", "1") == "0":
        return None
    try:
        text = resources.files("catchmap.control").joinpath("compiled.c").read_text()
    except OSError:  # an install without its C source: the Python
        return None
    lib = load_compiled("catchmap_control", text, _SIGNATURES, FLAGS)
    return lib if lib is not None and lib.cm_control_settings_size() == SIZE else None


class CompiledCycles:
    """The compiled cycles of one :class:`catchmap.control.direct.CatchController`.

    Args:
        controller: the controller, a 4-joint arm's (its servo, shield, hand and guard give
            the settings; they are constant for its life).
        lib: :func:`library`.

    See :func:`compiled_cycles`, which builds one where it applies.
    """

    def __init__(self, controller, lib: ctypes.CDLL) -> None:
        self.controller = controller
        shield, guard = controller.shield, controller._guard
        s = np.zeros(SIZE)
        s[KP : KP + 4], s[KD : KD + 4] = controller.servo.kp, controller.servo.kd
        s[TAU_MAX : TAU_MAX + 4] = controller.servo.tau_max
        s[REF_DECEL : REF_DECEL + 4] = shield.decel
        s[REF_LOW : REF_LOW + 4], s[REF_HIGH : REF_HIGH + 4] = shield.low, shield.high
        s[ARM_DECEL : ARM_DECEL + 4] = shield.arm_decel
        s[ARM_LOW : ARM_LOW + 4], s[ARM_HIGH : ARM_HIGH + 4] = shield.arm_low, shield.arm_high
        s[QD_MAX : QD_MAX + 4] = shield.qd_max
        s[FINGER_LOW : FINGER_LOW + 6] = guard.finger_low
        s[FINGER_HIGH : FINGER_HIGH + 6] = guard.finger_high
        s[MAX_ANGLE], s[MAX_SPEED] = MAX_JOINT_ANGLE_RAD, MAX_JOINT_SPEED_RAD_S
        self._settings, self._pose = s, s[HOLD_Q : HOLD_Q + 4]
        self._fingers = s[FINGERS : FINGERS + 6]
        self._in, self._out = np.zeros(20), np.zeros(10)
        buffers = (s.ctypes.data, self._in.ctypes.data, self._out.ctypes.data)
        self._hold = functools.partial(lib.cm_hold, *buffers)
        self._servo = functools.partial(lib.cm_servo_passing, *buffers)

    def servo(self, ref: Reference, tau_ff: np.ndarray, q: np.ndarray, qd: np.ndarray):
        """The servo's torque on ``ref`` [N m], shape (4,), where the shield passes it
        unchanged (recorded in the shield as :meth:`LimitShield.shape` records it); None
        where the shield must shape it."""
        vectors = (ref.q, ref.qd, tau_ff, q, qd)
        if True in self.controller.shield.engaged.tolist() or not all(map(_vector4, vectors)):
            return None
        inputs = self._in
        inputs[:4], inputs[4:8], inputs[8:12], inputs[12:16], inputs[16:] = vectors
        if not self._servo():
            return None
        self.controller.shield.passed(ref)
        return self._out[:4].copy()

    def hold(self, time_s: float, joints: JointState) -> Command | None:
        """This cycle's command, or None where the Python cycle must run it."""
        c = self.controller
        guard, shield, hand = c._guard, c.shield, c.hand
        if guard.fault or not hand.settled or True in shield.engaged.tolist():
            return None
        q, qd = getattr(joints, "q", None), getattr(joints, "qd", None)
        if not (_vector4(q) and _vector4(qd)):
            return None
        self._pose[:], self._fingers[:] = c._hold_q, hand.target
        inputs = self._in
        inputs[:4], inputs[4:8], inputs[8:12] = q, qd, c.robot.gravity(q)
        if not self._hold():
            return None
        zero = np.zeros(4)
        out = self._out
        command = Command(
            out[:4].copy(),
            out[4:].copy(),
            "hold",
            c._hold_q.copy(),
            zero.copy(),
            False,
            None,
            c.failure,
        )
        guard.passed(time_s, q, command)
        shield.passed(Reference(c._hold_q, zero, zero))
        return command


def compiled_cycles(controller) -> CompiledCycles | None:
    """The controller's compiled cycles, or None where there are none: no compiler, or an
    arm other than the 4-joint one the C is laid out for (its guard clipping at the
    servo's torque limits)."""
    lib = library()
    if lib is None or controller.robot.nq != 4:
        return None
    if not np.array_equal(controller._guard._tau_low, -controller.servo.tau_max):
        return None
    return CompiledCycles(controller, lib)


def _vector4(x) -> bool:
    return type(x) is np.ndarray and x.dtype == _FLOAT and x.shape == (4,)
