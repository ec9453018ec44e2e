#include "catchmap/flight.hpp"

#include <cmath>

#include "ball_math.hpp"

namespace catchmap {

void fly(const double* x, int n, double dt, int turn, const std::uint8_t* on, double* out) {
  const BallModel model{x[6], x[7], x[8], {x[9], x[10], x[11]}};
  const double h = dt / 4, zero[3] = {0.0, 0.0, 0.0};
  const double *gust = x + 12, *r = x + 15;
  double p[3], v[3];
  for (int i = 0; i < 3; i++) p[i] = x[i], v[i] = x[3 + i];
  for (int step = 0; step <= n; step++) {
    if (step == turn) {
      double u[3];
      for (int i = 0; i < 3; i++)
        u[i] = (r[3 * i] * v[0] + r[3 * i + 2] * v[2]) + r[3 * i + 1] * v[1];
      for (int i = 0; i < 3; i++) v[i] = u[i];
    }
    const double* extra = on[step] ? gust : zero;
    double* row = out + 9 * step;
    for (int i = 0; i < 3; i++) row[i] = p[i], row[3 + i] = v[i];
    acceleration(model, v, extra, row + 6);
    if (step == n) break;
    for (int s = 0; s < 4; s++) rk4_step(model, h, extra, p, v);
  }
}

namespace {

double distance2(const double q[3], const double c[3]) {
  const double a = q[0] - c[0], b = q[1] - c[1], d = q[2] - c[2];
  return a * a + b * b + d * d;
}

// The cubic Hermite curve of a step of length h at fraction u, and its velocity.
void hermite(const double p0[3], const double v0[3], const double p1[3], const double v1[3],
             double h, double u, double p[3], double v[3]) {
  const double u2 = u * u, u3 = u2 * u;
  for (int i = 0; i < 3; i++) {
    p[i] = (2 * u3 - 3 * u2 + 1) * p0[i] + (u3 - 2 * u2 + u) * h * v0[i] +
           (-2 * u3 + 3 * u2) * p1[i] + (u3 - u2) * h * v1[i];
    v[i] = ((6 * u2 - 6 * u) * p0[i] + (3 * u2 - 4 * u + 1) * h * v0[i] +
            (-6 * u2 + 6 * u) * p1[i] + (3 * u2 - 2 * u) * h * v1[i]) /
           h;
  }
}

}  // namespace

bool first_entry(const BallModel& ball, const double p[3], const double v[3],
                 const double center[3], double radius, int steps, double h, double out[7]) {
  const double r2 = radius * radius, calm[3] = {0.0, 0.0, 0.0};
  double p0[3] = {p[0], p[1], p[2]}, v0[3] = {v[0], v[1], v[2]};
  if (!(distance2(p0, center) > r2)) return false;  // inside (or not a number)
  for (int k = 0; k < steps; k++) {
    double p1[3] = {p0[0], p0[1], p0[2]}, v1[3] = {v0[0], v0[1], v0[2]};
    rk4_step(ball, h, calm, p1, v1);
    if (distance2(p1, center) <= r2) {
      double lo = 0.0, hi = 1.0, q[3], w[3];
      for (int n = 0; n < 30; n++) {
        const double u = 0.5 * (lo + hi);
        hermite(p0, v0, p1, v1, h, u, q, w);
        (distance2(q, center) <= r2 ? hi : lo) = u;
      }
      hermite(p0, v0, p1, v1, h, hi, q, w);
      out[0] = (k + hi) * h;
      for (int i = 0; i < 3; i++) out[1 + i] = q[i], out[4 + i] = w[i];
      return true;
    }
    if (p1[2] < 0.0 || !std::isfinite(p1[2])) return false;
    for (int i = 0; i < 3; i++) p0[i] = p1[i], v0[i] = v1[i];
  }
  return false;
}

}  // namespace catchmap
