/* A step of the catching scene (simulation.py, Simulation.step) in two calls around
 * mj_step: before it the arm's torque envelope, the finger targets, the free ball's drag,
 * Magnus and gust forces; after it the geoms the ball touches. mj_step itself is called
 * through MuJoCo's Python bindings, which turn its fatal errors into exceptions (called from
 * here, MuJoCo's default handler would end the process).
 *
 * The same floating-point operations in the same order as the Python step
 * (-ffp-contract=off): the envelope's clips on doubles (NaN passed on as NumPy's
 * minimum/maximum pass it), the cross product term by term as _cross forms it, and |v|² by
 * the very dot product NumPy's v.dot(v) calls (its bundled OpenBLAS's ddot, passed in as a
 * function pointer), so the two paths step the same world bit for bit.
 *
 * The settings (doubles, indices included) are laid out by native.py's NativeStep; a
 * replayed flight, and the step at which a generated throw's deflection turns its velocity,
 * stay in Python.
 */
#include <math.h>
#include <stdint.h>
#include <mujoco/mujoco.h>

/* cblas_ddot with 64-bit integers, as NumPy's OpenBLAS exports it (arguments by value). */
typedef double (*ddot_t)(int64_t, const double *, int64_t, const double *, int64_t);

enum {
    S_ARM_ACT = 0,      /* 4: the arm's actuators */
    S_ARM_DOF = 4,      /* 4: the arm's joints' dofs */
    S_GAIN = 8,         /* 4: the envelope's slope [N m s/rad] */
    S_QD_MAX = 12,      /* 4: the speed limits [rad/s] */
    S_TAU_MAX = 16,     /* 4: the torque limits [N m] */
    S_FINGER_ACT = 20,  /* 6: the fingers' actuators */
    S_BALL_BODY = 26,
    S_BALL_DOF = 27,
    S_BALL_GEOM = 28,
    S_DRAG = 29,        /* -m k: the drag force over |v| v */
    S_MAGNUS = 30,      /* m k_M: the Magnus force over w x v */
    S_LIFT = 31,        /* 1: the ball has lift (Magnus), 0: none */
    S_GUST = 32,        /* 3: the gust's force [N] */
    S_GUST_FROM = 35,   /* the gust blows while from <= t < until [s] */
    S_GUST_UNTIL = 36,
    S_FINGERS_GIVEN = 37, /* per call: 1 if S_FINGERS holds targets */
    S_TAU = 38,         /* 4, per call: the arm's torques [N m] */
    S_FINGERS = 42,     /* 6, per call: the finger targets [rad] */
    S_SIZE = 48
};

static double clip(double x, double low, double high)
{
    x = (x >= low || x != x) ? x : low;
    return (x <= high || x != x) ? x : high;
}

/* Before mj_step: the arm's controls within the envelope, the finger targets, the ball's
 * applied force. */
void cm_sim_before(const double *s, ddot_t ddot, mjData *d)
{
    for (int j = 0; j < 4; ++j) {
        const double v = d->qvel[(int)s[S_ARM_DOF + j]];
        const double k = s[S_GAIN + j], w = s[S_QD_MAX + j], t_max = s[S_TAU_MAX + j];
        const double upper = clip(k * (w - v), -t_max, t_max);
        const double lower = clip(k * (-w - v), -t_max, t_max);
        d->ctrl[(int)s[S_ARM_ACT + j]] = clip(s[S_TAU + j], lower, upper);
    }
    if (s[S_FINGERS_GIVEN] != 0.0)
        for (int j = 0; j < 6; ++j)
            d->ctrl[(int)s[S_FINGER_ACT + j]] = s[S_FINGERS + j];
    const double t = d->time;
    const int dof = (int)s[S_BALL_DOF];
    const double *v = d->qvel + dof;
    const double speed = s[S_DRAG] * sqrt(ddot(3, v, 1, v, 1));
    double force[3] = {speed * v[0], speed * v[1], speed * v[2]};
    if (s[S_LIFT] != 0.0) {
        const double *w = d->qvel + dof + 3;
        const double c[3] = {w[1] * v[2] - w[2] * v[1], w[2] * v[0] - w[0] * v[2],
                             w[0] * v[1] - w[1] * v[0]};
        for (int i = 0; i < 3; ++i)
            force[i] += s[S_MAGNUS] * c[i];
    }
    if (s[S_GUST_FROM] <= t && t < s[S_GUST_UNTIL])
        for (int i = 0; i < 3; ++i)
            force[i] += s[S_GUST + i];
    double *applied = d->xfrc_applied + 6 * (int)s[S_BALL_BODY];
    for (int i = 0; i < 3; ++i)
        applied[i] = force[i];
}

/* After mj_step: writes the geoms the ball touches (at most max_contacts) and returns how
 * many it touches (more than max_contacts: the caller scans them itself). */
int cm_sim_contacts(const double *s, const mjData *d, int32_t *contacts, int max_contacts)
{
    const int ball = (int)s[S_BALL_GEOM];
    int count = 0;
    for (int i = 0; i < d->ncon; ++i) {
        const int a = d->contact[i].geom[0], b = d->contact[i].geom[1];
        if (a == ball || b == ball) {
            if (count < max_contacts)
                contacts[count] = a == ball ? b : a;
            ++count;
        }
    }
    return count;
}

/* The settings' length, for the Python side to check its layout against. */
int cm_sim_settings_size(void)
{
    return S_SIZE;
}
