/* The direct controller's cycle at rest (direct.py, phase "hold"), guard included, for the
 * cycles where nothing but the arithmetic happens: the joints sane (finite, within the
 * guard's bounds), the rest pose's reference passing the limit shield unchanged and the
 * measured arm able to stop inside its limits (limits.py, _all_safe), the fingers settled.
 * Then the torque is the servo's gravity compensation plus PD on the rest pose, clipped to
 * the torque limits, and the finger targets clipped to their range, as the Python cycle
 * computes them (servo.py, guard.py), the same operations in the same order
 * (-ffp-contract=off). Anything else (a joint state the guard would refuse, a shield that
 * would brake, a torque that is not finite) returns 0 and the Python cycle runs instead.
 *
 * The settings are laid out by hold.py's CompiledHold; the gravity torque g(q) comes in
 * computed by Pinocchio, as the Python cycle gets it.
 */
#include <math.h>

enum {
    H_HOLD_Q = 0,       /* 4: the rest pose [rad] */
    H_KP = 4,           /* 4 [N m/rad] */
    H_KD = 8,           /* 4 [N m s/rad] */
    H_TAU_MAX = 12,     /* 4 [N m] */
    H_REF_DECEL = 16,   /* 4: the references' braking deceleration [rad/s^2] */
    H_REF_LOW = 20,     /* 4: the references' limits [rad] */
    H_REF_HIGH = 24,
    H_ARM_DECEL = 28,   /* 4: the measured arm's deceleration [rad/s^2] */
    H_ARM_LOW = 32,     /* 4: the measured arm's limits [rad] */
    H_ARM_HIGH = 36,
    H_QD_MAX = 40,      /* 4 [rad/s] */
    H_FINGERS = 44,     /* 6: the settled finger targets [rad] */
    H_FINGER_LOW = 50,  /* 6: their range [rad] */
    H_FINGER_HIGH = 56,
    H_MAX_ANGLE = 62,   /* the guard's bound on |q| [rad] */
    H_MAX_SPEED = 63,   /* the guard's bound on |qd| [rad/s] */
    H_SIZE = 64
};

/* The guard's _bounded test of one value: finite and within +-bound. */
static int bounded(double x, double bound)
{
    return isfinite(x) && -bound <= x && x <= bound;
}

/* limits.py _all_safe for one joint: inside [low, high] and stopping inside them. */
static int safe(double x, double v, double decel, double low, double high)
{
    const double stopped_at = x + v * fabs(v) / (2.0 * decel);
    return low <= x && x <= high && low <= stopped_at && stopped_at <= high;
}

/* np.minimum(np.maximum(x, low), high) for finite x. */
static double clip(double x, double low, double high)
{
    x = x >= low ? x : low;
    return x <= high ? x : high;
}

/* in: q[4], qd[4], g(q)[4]; out: tau[4], finger targets[6]. Returns 1 where out holds the
 * cycle's command, 0 where the Python cycle must run. */
int cm_hold(const double *s, const double *in, double *out)
{
    const double *q = in, *qd = in + 4, *g = in + 8;
    for (int j = 0; j < 4; ++j)
        if (!bounded(q[j], s[H_MAX_ANGLE]) || !bounded(qd[j], s[H_MAX_SPEED]))
            return 0;
    for (int j = 0; j < 4; ++j) {
        const double m = s[H_QD_MAX + j];
        if (!(-m <= 0.0 && 0.0 <= m))
            return 0;
        if (!safe(s[H_HOLD_Q + j], 0.0, s[H_REF_DECEL + j], s[H_REF_LOW + j], s[H_REF_HIGH + j]))
            return 0;
    }
    for (int j = 0; j < 4; ++j)
        if (!safe(q[j], qd[j], s[H_ARM_DECEL + j], s[H_ARM_LOW + j], s[H_ARM_HIGH + j]))
            return 0;
    for (int j = 0; j < 4; ++j) {
        const double tau = g[j] + s[H_KP + j] * (s[H_HOLD_Q + j] - q[j]) +
                           s[H_KD + j] * (0.0 - qd[j]);
        if (!isfinite(tau))
            return 0;
        const double m = s[H_TAU_MAX + j];
        out[j] = clip(clip(tau, -m, m), -m, m);
    }
    for (int j = 0; j < 6; ++j) {
        const double f = s[H_FINGERS + j];
        if (!isfinite(f))
            return 0;
        out[4 + j] = clip(f, s[H_FINGER_LOW + j], s[H_FINGER_HIGH + j]);
    }
    return 1;
}

/* The settings' length, for the Python side to check its layout against. */
int cm_hold_settings_size(void)
{
    return H_SIZE;
}
