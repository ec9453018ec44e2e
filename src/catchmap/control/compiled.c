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
 * cm_track: a whole tracking cycle (phase "track", a ball measured), the guard included: the
 * joints and the ball sane, the ball not on the palm yet (the catch frame's forward
 * kinematics, see palm_clear), the mapping's generated cycle called (catchmap.mapping.fast),
 * its residual, the torque it asks within the decline ratio, s still below 0, the servo on
 * its reference where the shield passes it, the hand's finger step (closing where the catch
 * is due), the torque and the finger targets clipped as the guard clips them.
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
    H_PLACEMENTS = 64,  /* 5 x 12: the joints' placements in their parents and the catch
                         * frame's in the last joint, each R (row-major) then p */
    H_ON_PALM = 124,    /* the on-palm radius [m] (not > 0: no on-palm test) */
    H_PALM_EPS = 125,   /* what the forward kinematics may differ from Pinocchio's by [m] */
    H_Q_ALPHA = 126,    /* the elbow's angle at the catch [rad] */
    H_DECLINE = 127,    /* the decline ratio [-] */
    H_RESIDUAL = 128,   /* the largest residual of the mapping's cycle [m] */
    H_BALL_P = 129,     /* the guard's bounds on the ball: position [m] */
    H_BALL_V = 130,     /* speed [m/s] */
    H_BALL_A = 131,     /* acceleration [m/s^2] */
    H_FINGER_STEP = 132, /* the fingers' step per cycle [rad] */
    H_CLOSE_WITHIN = 133, /* the hand closes when the catch is due within this [s] */
    H_FINGERS_CLOSED = 134, /* 6 [rad] */
    H_ELBOW_SLOT = 140, /* the elbow among the mapped joints (an index, as a double) */
    H_SIZE = 144
};

/* The track cycle's inputs and outputs (compiled.py's CompiledCycles._track_in, _track_out). */
enum {
    I_P = 0, I_V = 3, I_A = 6, I_T = 9, I_Q = 10, I_QD = 14, I_TARGET = 18, I_GOAL = 24,
    I_PALM_TEST = 30, I_CAN_CLOSE = 31, I_SETTLED = 32, I_SIZE = 33,
    O_TAU = 0, O_FINGERS = 4, O_S = 10, O_TIME_TO = 11, O_SIZE = 12
};

/* The mapping's generated cycle (casadi's calling convention) and its buffers: arg[0..4]
 * = r, r', r'', alpha, q_warm; res[0..6] = q_d, qd_d, qdd_d, tau_d, q_map, residual, qd_map
 * (q_map is q_warm: the generated code reads all of the warm start before it writes). */
typedef int (*cm_casadi_fn)(const double **arg, double **res, long long *iw, double *w, int mem);
struct cm_mapping {
    cm_casadi_fn fn;
    double **arg;
    double **res;
    long long *iw;
    double *w;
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

/* The servo's torque out[4] on the reference (q_ref, qd_ref) with the feed-forward tau_ff
 * and the measured (q, qd): 1 where the shield passes the reference, 0 where the Python must
 * shape it (or the torque is not finite). */
static int servo_passing(const double *s, const double *q_ref, const double *qd_ref,
                         const double *tau_ff, const double *q, const double *qd, double *out)
{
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

/* in: the reference's q[4], qd[4], the feed-forward torque[4], the measured q[4], qd[4];
 * out: tau[4]. */
int cm_servo_passing(const double *s, const double *in, double *out)
{
    return servo_passing(s, in, in + 4, in + 8, in + 12, in + 16, out);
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

/* a = a * b for rigid transforms laid out as R (row-major) then p. */
static void compose(double *a, const double *b)
{
    double r[9], p[3];
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
        p[i] = a[3 * i] * b[9] + a[3 * i + 1] * b[10] + a[3 * i + 2] * b[11] + a[9 + i];
    }
    for (int k = 0; k < 9; ++k)
        a[k] = r[k];
    for (int k = 0; k < 3; ++k)
        a[9 + k] = p[k];
}

/* The catch frame in the world at q: four revolute joints about their z axes in series, as
 * in the arm's Pinocchio model (compiled.py checks that it is that model). */
void cm_catch_pose(const double *s, const double *q, double *pose)
{
    static const double identity[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    for (int k = 0; k < 12; ++k)
        pose[k] = identity[k];
    for (int j = 0; j < 4; ++j) {
        const double c = cos(q[j]), n = sin(q[j]);
        const double rz[12] = {c, -n, 0, n, c, 0, 0, 0, 1, 0, 0, 0};
        compose(pose, s + H_PLACEMENTS + 12 * j);
        compose(pose, rz);
    }
    compose(pose, s + H_PLACEMENTS + 48);
}

/* Whether the ball at p is certainly not on the palm (direct.py CatchController._on_palm):
 * farther out along the palm's normal than the catch frame, or behind it but off the palm's
 * axis by more than the radius, each by more than H_PALM_EPS, which this forward kinematics
 * cannot differ from Pinocchio's by (checked at setup against it). Where it is near either
 * border, or on the palm, 0: the Python decides. */
static int palm_clear(const double *s, const double *q, const double *p)
{
    double pose[12], offset[3], rest[3];
    cm_catch_pose(s, q, pose);
    for (int i = 0; i < 3; ++i)
        offset[i] = p[i] - pose[9 + i];
    const double out = pose[2] * offset[0] + pose[5] * offset[1] + pose[8] * offset[2];
    const double eps = s[H_PALM_EPS];
    if (out > eps)
        return 1;
    if (!(out < -eps))
        return 0;
    for (int i = 0; i < 3; ++i)
        rest[i] = offset[i] - out * pose[3 * i + 2];
    const double off_axis = sqrt(rest[0] * rest[0] + rest[1] * rest[1] + rest[2] * rest[2]);
    return off_axis > s[H_ON_PALM] + eps;
}

/* The ball's and the joints' states as the guard accepts them (guard.py sane_ball, sane_joints). */
static int sane_inputs(const double *s, const double *in)
{
    if (!isfinite(in[I_T]))
        return 0;
    for (int i = 0; i < 3; ++i)
        if (!bounded(in[I_P + i], s[H_BALL_P]) || !bounded(in[I_V + i], s[H_BALL_V]) ||
            !bounded(in[I_A + i], s[H_BALL_A]))
            return 0;
    for (int j = 0; j < 4; ++j)
        if (!bounded(in[I_Q + j], s[H_MAX_ANGLE]) || !bounded(in[I_QD + j], s[H_MAX_SPEED]))
            return 0;
    return 1;
}

/* The hand's targets after this cycle (hand.py Hand.close_if_due, then Hand.targets), clipped
 * as the guard clips them; 0 where one is not finite. */
static int finger_targets(const double *s, const double *in, int closing, double *out)
{
    const double *goal = closing ? s + H_FINGERS_CLOSED : in + I_GOAL;
    const int settled = closing ? 0 : in[I_SETTLED] != 0.0;
    const double step = s[H_FINGER_STEP];
    for (int k = 0; k < 6; ++k) {
        const double target = in[I_TARGET + k];
        if (!isfinite(target) || !isfinite(goal[k]))
            return 0; /* np.clip passes a NaN on, clip() does not */
        const double f = settled ? target : target + clip(goal[k] - target, -step, step);
        if (!isfinite(f))
            return 0;
        out[O_FINGERS + k] = clip(f, s[H_FINGER_LOW + k], s[H_FINGER_HIGH + k]);
    }
    return 1;
}

/* One tracking cycle. Returns 1 where out holds its command (O_TAU, O_FINGERS) and what the
 * Python keeps of it (O_S; O_TIME_TO, NaN where s does not rise); 0 where the Python cycle
 * must run it, nothing changed; 2 where the mapping's cycle has run (its buffers hold this
 * cycle's results) and the Python must go on from there (a residual too large, a torque
 * declined, the catch, a reference the shield shapes). */
int cm_track(const double *s, const struct cm_mapping *map, const double *in, double *out)
{
    if (!sane_inputs(s, in))
        return 0;
    if (in[I_PALM_TEST] != 0.0 && s[H_ON_PALM] > 0 && !palm_clear(s, in + I_Q, in + I_P))
        return 0;
    for (int i = 0; i < 3; ++i) {
        map->arg[0][i] = in[I_P + i];
        map->arg[1][i] = in[I_V + i];
        map->arg[2][i] = in[I_A + i];
    }
    if (map->fn((const double **)map->arg, map->res, map->iw, map->w, 0) != 0)
        return 2;
    const double *q_d = map->res[0], *qd_d = map->res[1], *tau_d = map->res[3];
    if (!(map->res[5][0] <= s[H_RESIDUAL]))
        return 2;
    const int slot = (int)s[H_ELBOW_SLOT];
    const double sv = map->res[4][slot] - s[H_Q_ALPHA], s_dot = map->res[6][slot];
    const double time_to = s_dot > 0 ? -sv / s_dot : NAN;
    for (int j = 0; j < 4; ++j)
        if (!(fabs(tau_d[j]) / s[H_TAU_MAX + j] <= s[H_DECLINE]))
            return 2;
    if (sv >= 0.0)
        return 2;
    for (int j = 0; j < 4; ++j)
        if (!isfinite(q_d[j]) || !isfinite(qd_d[j]))
            return 2;
    if (!servo_passing(s, q_d, qd_d, tau_d, in + I_Q, in + I_QD, out + O_TAU))
        return 2;
    for (int j = 0; j < 4; ++j) {
        const double m = s[H_TAU_MAX + j];
        out[O_TAU + j] = clip(out[O_TAU + j], -m, m); /* the guard's clip, after the servo's */
    }
    const int closing = in[I_CAN_CLOSE] != 0.0 && s_dot > 0 && time_to <= s[H_CLOSE_WITHIN];
    if (!finger_targets(s, in, closing, out))
        return 2;
    out[O_S] = sv;
    out[O_TIME_TO] = time_to;
    return 1;
}

/* The track cycle's input and output lengths, for the Python side to check against. */
int cm_track_sizes(void)
{
    return 100 * I_SIZE + O_SIZE;
}

/* The settings' length, for the Python side to check its layout against. */
int cm_control_settings_size(void)
{
    return H_SIZE;
}
