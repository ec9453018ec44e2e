/* The direct controller's cycles where they are only arithmetic (direct.py), in C:
 *
 * cm_servo_passing: the servo on a reference that the limit shield passes unchanged
 * (limits.py LimitShield._passes with no joint held back, which the caller checks; then
 * servo.py Servo.torque): the reference's speeds within the limits, the reference and the
 * measured arm able to stop inside their limits, the torque tau_ff + PD clipped to the
 * torque limits.
 *
 * cm_hold: a whole cycle at rest (phase "hold"), the guard included: the joints sane
 * (finite, within the guard's bounds), the rest pose passing the shield, the servo's
 * gravity compensation plus PD on it, the torque and the settled finger targets clipped as
 * the guard clips them (guard.py).
 *
 * The same operations in the same order as the Python (-ffp-contract=off), so the results
 * are the same bit for bit. Anything else (a joint state the guard would refuse, a reference
 * the shield would brake, a torque that is not finite) returns 0 and the Python runs
 * instead. The settings are laid out by compiled.py's CompiledCycles; the feed-forward
 * torque (gravity at rest) comes in computed by Pinocchio, as the Python cycle gets it.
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

/* np.minimum(np.maximum(x, low), high) for finite x and bounds; at a tie NumPy's maximum
 * and minimum return their second argument (np.maximum(-0.0, 0.0) is +0.0). */
static double clip(double x, double low, double high)
{
    x = x > low ? x : low;
    return x < high ? x : high;
}

/* The servo's torque, clipped to the limits as Servo.torque clips it; 0 if not finite. */
static int servo(const double *s, int j, double tau_ff, double q_ref, double qd_ref, double q,
                 double qd, double *tau)
{
    const double t = tau_ff + s[H_KP + j] * (q_ref - q) + s[H_KD + j] * (qd_ref - qd);
    if (!isfinite(t))
        return 0;
    const double m = s[H_TAU_MAX + j];
    *tau = clip(t, -m, m);
    return 1;
}

/* in: the reference's q[4], qd[4], the feed-forward torque[4], the measured q[4], qd[4];
 * out: tau[4]. Returns 1 where the shield passes the reference (out holds the servo's
 * torque), 0 where the Python must shape it. */
int cm_servo_passing(const double *s, const double *in, double *out)
{
    const double *q_ref = in, *qd_ref = in + 4, *tau_ff = in + 8, *q = in + 12, *qd = in + 16;
    for (int j = 0; j < 4; ++j) {
        const double m = s[H_QD_MAX + j];
        if (!(-m <= qd_ref[j] && qd_ref[j] <= m))
            return 0;
        if (!safe(q_ref[j], qd_ref[j], s[H_REF_DECEL + j], s[H_REF_LOW + j], s[H_REF_HIGH + j]))
            return 0;
        if (!safe(q[j], qd[j], s[H_ARM_DECEL + j], s[H_ARM_LOW + j], s[H_ARM_HIGH + j]))
            return 0;
    }
    for (int j = 0; j < 4; ++j)
        if (!servo(s, j, tau_ff[j], q_ref[j], qd_ref[j], q[j], qd[j], out + j))
            return 0;
    return 1;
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
        double tau;
        if (!servo(s, j, g[j], s[H_HOLD_Q + j], 0.0, q[j], qd[j], &tau))
            return 0;
        const double m = s[H_TAU_MAX + j];
        out[j] = clip(tau, -m, m); /* the guard's clip, after the servo's */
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
int cm_control_settings_size(void)
{
    return H_SIZE;
}
