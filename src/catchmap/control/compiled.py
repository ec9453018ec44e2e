"""The direct controller's cycles compiled where they are the plain case (``compiled.c``).

Three pieces of :class:`catchmap.control.direct.CatchController`'s cycle run in C:

- :meth:`CompiledCycles.servo`: the servo on a reference the limit shield passes unchanged
  (following, braking, resting, tracking without a new measurement: every cycle whose
  reference it lets through): its first test and the computed-torque + PD law in one call.
- :meth:`CompiledCycles.hold`: a whole cycle at rest, most of a caught throw's cycles (the
  arm holds the ball half a second at measured rest before the throw ends), where it is only
  gravity compensation plus PD on the rest pose: the guard has not faulted, the joint state
  is four floats each that the guard accepts, the shield holds no joint back and passes the
  rest pose with the measured arm able to stop inside its limits, the fingers have settled.
- :meth:`CompiledCycles.track`: a whole tracking cycle with a ball measured: the guard's
  checks on ball, joints and time, the on-palm test (the catch frame's pose by the C's own
  kinematics, deciding only away from the test's borders), the mapping's generated cycle
  called from C on :class:`catchmap.mapping.fast.FastMapping`'s own buffers, its residual,
  the decline ratio, s still below 0, the servo where the shield passes, the hand's finger
  step and the guard's clips.

Feed-forward torques come from Pinocchio (gravity at rest) or from the mapping's generated
code as in the Python cycle; the C makes the checks and the arithmetic in NumPy's order, so
commands and the state left behind are the same bit for bit (tests). Where a condition
fails the C says so and the Python, which is the reference, runs instead: before anything
has changed, or, in a tracking cycle whose mapping has run, with its results already in
their buffers. The settings (gains, limits, the hand's timing, the mapping's constants) are
read once: they are constant for a controller's life. ``CATCHMAP_NATIVE_CONTROL=0``: the
Python always.
"""

from __future__ import annotations

import ctypes
import functools
import math
import operator

import numpy as np

from catchmap.control.guard import (
    MAX_BALL_ACCEL_MPS2,
    MAX_BALL_POSITION_M,
    MAX_BALL_SPEED_MPS,
    MAX_JOINT_ANGLE_RAD,
    MAX_JOINT_SPEED_RAD_S,
)
from catchmap.control.servo import Reference
from catchmap.control.types import BallState, Command, JointState
from catchmap.native import load_packaged

FLAGS = ("-O2", "-ffp-contract=off")  # no fused multiply-adds: NumPy's rounding
_P = ctypes.c_void_p
_SIGNATURES = {
    "cm_hold": (ctypes.c_int, [_P, _P, _P]),
    "cm_servo_passing": (ctypes.c_int, [_P, _P, _P]),
    "cm_track": (ctypes.c_int, [_P, _P, _P, _P]),
    "cm_catch_pose": (None, [_P, _P, _P]),
    "cm_control_settings_size": (ctypes.c_int, []),
    "cm_track_sizes": (ctypes.c_int, []),
}
# The settings' layout (compiled.c's enum).
HOLD_Q, KP, KD, TAU_MAX, REF_DECEL, REF_LOW, REF_HIGH = 0, 4, 8, 12, 16, 20, 24
ARM_DECEL, ARM_LOW, ARM_HIGH, QD_MAX, FINGERS, FINGER_LOW, FINGER_HIGH = 28, 32, 36, 40, 44, 50, 56
MAX_ANGLE, MAX_SPEED, PLACEMENTS = 62, 63, 64
ON_PALM, PALM_EPS, Q_ALPHA, DECLINE = 124, 125, 126, 127
RESIDUAL, BALL_P, BALL_V, BALL_A, FINGER_STEP, CLOSE_WITHIN = 128, 129, 130, 131, 132, 133
FINGERS_CLOSED, ELBOW_SLOT, SIZE = 134, 140, 144
# The track cycle's inputs and outputs.
I_P, I_V, I_A, I_T, I_Q, I_QD, I_TARGET, I_GOAL = 0, 3, 6, 9, 10, 14, 18, 24
I_PALM_TEST, I_CAN_CLOSE, I_SETTLED, I_SIZE = 30, 31, 32, 33
O_TAU, O_FINGERS, O_S, O_TIME_TO, O_SIZE = 0, 4, 10, 11, 12
# How far the C forward kinematics of the catch frame may be from Pinocchio's [m]: the
# on-palm test decides in C only farther than this from its borders (it is checked at
# setup to be within a thousandth of it).
PALM_EPS_M = 1e-9
_FLOAT = np.dtype(float)


class _Mapping(ctypes.Structure):
    """compiled.c's struct cm_mapping: the mapping's generated cycle and its buffers."""

    _fields_ = [("fn", _P), ("arg", _P), ("res", _P), ("iw", _P), ("w", _P)]


@functools.cache
def library() -> ctypes.CDLL | None:
    """``compiled.c`` compiled, or None (no compiler, its layout not this module's, or
    ``CATCHMAP_NATIVE_CONTROL=0``)."""
    source = ("compiled.c",)
    lib = load_packaged(
        "catchmap_control",
        "catchmap.control",
        source,
        "CATCHMAP_NATIVE_CONTROL",
        _SIGNATURES,
        FLAGS,
    )
    if lib is None or lib.cm_control_settings_size() != SIZE:
        return None
    return lib if lib.cm_track_sizes() == 100 * I_SIZE + O_SIZE else None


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
        self._rest: Reference | None = None  # the shield's record of the rest pose
        buffers = (s.ctypes.data, self._in.ctypes.data, self._out.ctypes.data)
        self._hold = functools.partial(lib.cm_hold, *buffers)
        self._servo = functools.partial(lib.cm_servo_passing, *buffers)
        self._track_in, self._track_out = np.zeros(I_SIZE), np.zeros(O_SIZE)
        self._mapping = _track_settings(controller, s)  # the struct cm_track calls through
        self._track = None
        if self._mapping is not None:
            self._track = functools.partial(
                lib.cm_track,
                s.ctypes.data,
                ctypes.addressof(self._mapping),
                self._track_in.ctypes.data,
                self._track_out.ctypes.data,
            )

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
        measured = _joint_vectors(joints)
        if measured is None:
            return None
        q, qd = measured
        hold_q = c._hold_q
        self._pose[:], self._fingers[:] = hold_q, hand._target
        inputs = self._in
        inputs[:4], inputs[4:8], inputs[8:12] = q, qd, c.robot.gravity(q)
        if not self._hold():
            return None
        out = self._out
        command = Command(
            out[:4].copy(),
            out[4:].copy(),
            "hold",
            hold_q.copy(),
            np.zeros(4),
            False,
            None,
            c.failure,
        )
        rest = self._rest
        if rest is None or rest.q is not hold_q:  # the rest pose's reference, made once
            rest = self._rest = Reference(hold_q, np.zeros(4), np.zeros(4))
        guard.passed(time_s, q, command)  # what changes state comes last
        shield.passed(rest)
        return command

    def track(self, time_s: float, ball: BallState | None, joints: JointState):
        """This tracking cycle's command, or None where the Python cycle must run it (with
        the mapping's cycle already run where ``controller._premapped`` says so)."""
        c = self.controller
        guard, hand = c._guard, c.hand
        if self._track is None or guard.fault or True in c.shield.engaged.tolist():
            return None
        t_last = guard._t_last
        if type(time_s) is not float or not (
            math.isfinite(time_s) and (t_last is None or time_s > t_last)
        ):
            return None  # the guard's clock would replace it
        if type(ball) is not BallState or ball.valid is not True or type(ball.t_s) is not float:
            return None
        measured = _joint_vectors(joints)
        if measured is None:
            return None
        q, qd = measured
        p, v, a = ball.p, ball.v, ball.a
        if not (_vector3(p) and _vector3(v) and _vector3(a)):
            return None
        inputs = self._track_in
        inputs[I_P:I_V], inputs[I_V:I_A], inputs[I_A:I_T], inputs[I_T] = p, v, a, ball.t_s
        inputs[I_Q:I_QD], inputs[I_QD:I_TARGET], inputs[I_TARGET:I_GOAL] = q, qd, hand._target
        inputs[I_GOAL:I_PALM_TEST] = hand._goal
        can_close = hand.t_close_s is None and hand.enabled
        inputs[I_PALM_TEST:] = (c._s_prev is not None, can_close, hand.settled)
        status = self._track()
        if status != 1:
            c._premapped = status == 2
            return None
        try:
            return self._tracked(time_s, q)
        except Exception as exc:  # the mapping has run: the guard's fault, not a rerun
            return guard.faulted(time_s, q, qd, exc)

    def _tracked(self, time_s: float, q: np.ndarray) -> Command:
        """What the Python's tracking cycle keeps of a cycle the C ran whole (direct.py's
        ``_mapping_cycle``, ``_track``, ``_track_command`` and the guard's checks)."""
        c, out = self.controller, self._track_out
        fast, hand = c.fast, c.hand
        c._qdd_des = fast.qdd.copy()
        c._t_ball = time_s
        c._last = (fast.q.copy(), fast.qd.copy(), fast.tau.copy())
        s, time_to = float(out[O_S]), float(out[O_TIME_TO])
        if time_to == time_to:  # s rises: the hand closes where the catch is due
            hand.close_if_due(time_s, time_to)
        c._s_prev = s
        hand.targets()  # the step the C took on the hand's targets
        q_d, qd_d = c._last[0], c._last[1]
        c.shield.passed(Reference(q_d, qd_d, c._qdd_des))
        command = Command(
            out[O_TAU:O_FINGERS].copy(),
            out[O_FINGERS:O_S].copy(),
            "track",
            q_d.copy(),
            qd_d.copy(),
            False,
            None,
            c.failure,
        )
        c._guard.passed(time_s, q, command)
        return command


def _track_settings(controller, settings: np.ndarray) -> _Mapping | None:
    """The tracking cycle's settings written into ``settings``, and the struct through which
    ``cm_track`` calls the mapping's generated cycle; None where the tracking cycle cannot
    run compiled (no compiled mapping, buffers not in the order compiled.c reads them, an
    arm whose forward kinematics is not compiled.c's)."""
    from catchmap.control.direct import MAX_MAPPING_RESIDUAL_M

    fast = controller.fast
    if fast is None or fast._cycle.library is None or not _write_kinematics(controller, settings):
        return None
    order = (
        (fast._r, fast._rd, fast._rdd, fast._alpha, fast.q_map),
        (
            *(fast.q, fast.qd, fast.qdd, fast.tau),
            *(fast.q_map, fast._residual, fast.qd_map),
        ),
    )
    if not all(map(_same_arrays, (fast._cycle.args, fast._cycle.results), order)):
        return None
    cfg, hand, spec, s = controller.config, controller.hand, controller.mapping.spec, settings
    s[ON_PALM], s[PALM_EPS], s[Q_ALPHA] = cfg.on_palm_m, PALM_EPS_M, spec.q_alpha
    s[DECLINE], s[RESIDUAL] = cfg.decline_ratio, MAX_MAPPING_RESIDUAL_M
    s[BALL_P], s[BALL_V], s[BALL_A] = MAX_BALL_POSITION_M, MAX_BALL_SPEED_MPS, MAX_BALL_ACCEL_MPS2
    s[FINGER_STEP], s[CLOSE_WITHIN] = hand.step_rad, hand.closing_time_s + hand.close_lead_s
    s[FINGERS_CLOSED : FINGERS_CLOSED + 6], s[ELBOW_SLOT] = hand.fingers_closed, spec.elbow_slot
    return _mapping_struct(fast._cycle)


def _same_arrays(given: list, expected: tuple) -> bool:
    return len(given) == len(expected) and all(map(operator.is_, given, expected))


def _mapping_struct(cycle) -> _Mapping:
    """The struct cm_mapping of a compiled CasADi function (fast.py's ``_Compiled``): its
    entry point, pointers to its argument and result arrays, and work arrays of the sizes
    the generated code asks for."""
    lib = ctypes.CDLL(str(cycle.library))
    sizes = [ctypes.c_longlong() for _ in range(4)]
    getattr(lib, f"{cycle.name}_work")(*(ctypes.byref(x) for x in sizes))
    n_arg, n_res, n_iw, n_w = (max(int(x.value), 1) for x in sizes)
    arg = (_P * max(n_arg, len(cycle.args)))(*(a.ctypes.data for a in cycle.args))
    res = (_P * max(n_res, len(cycle.results)))(*(r.ctypes.data for r in cycle.results))
    iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w)
    entry = ctypes.cast(getattr(lib, cycle.name), _P)
    mapping = _Mapping(
        entry, ctypes.addressof(arg), ctypes.addressof(res), iw.ctypes.data, w.ctypes.data
    )
    mapping.keep = (lib, arg, res, iw, w, cycle)
    return mapping


def _write_kinematics(controller, settings: np.ndarray) -> bool:
    """The catch frame's kinematic chain into the settings, where the arm is compiled.c's
    (four revolute joints about z in series, the catch frame on the last), and the C's
    forward kinematics within a thousandth of PALM_EPS_M of Pinocchio's on 200 poses."""
    robot = controller.robot
    model, frame = robot.model, robot.model.frames[robot.catch_frame]
    if model.njoints != 5 or frame.parentJoint != 4:
        return False
    for j in range(1, 5):
        if model.joints[j].shortname() != "JointModelRZ" or model.parents[j] != j - 1:
            return False
    placements = [model.jointPlacements[j] for j in range(1, 5)] + [frame.placement]
    for k, m in enumerate(placements):
        at = PLACEMENTS + 12 * k
        settings[at : at + 9], settings[at + 9 : at + 12] = m.rotation.reshape(-1), m.translation
    pose, lib = np.zeros(12), library()
    rng = np.random.default_rng(0)
    for q in rng.uniform(robot.q_min - 0.5, robot.q_max + 0.5, size=(200, 4)):
        lib.cm_catch_pose(settings.ctypes.data, q.ctypes.data, pose.ctypes.data)
        origin, axes = robot.catch_pose(q)
        error = max(np.max(np.abs(pose[9:] - origin)), np.max(np.abs(pose[:9] - axes.reshape(-1))))
        if not error <= 1e-3 * PALM_EPS_M:
            return False
    return True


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


def _joint_vectors(joints) -> tuple[np.ndarray, np.ndarray] | None:
    """(q, q̇) of a :class:`JointState` of 4-vectors of floats, the C's inputs; None for
    anything else, which the guard's cycle reads (a sensor object whose fields may raise
    is never read here)."""
    if type(joints) is not JointState:
        return None
    q, qd = joints.q, joints.qd
    return (q, qd) if _vector4(q) and _vector4(qd) else None


def _vector4(x) -> bool:
    return type(x) is np.ndarray and x.dtype == _FLOAT and x.shape == (4,)


def _vector3(x) -> bool:
    return type(x) is np.ndarray and x.dtype == _FLOAT and x.shape == (3,)
