#include "catchmap/flight.hpp"

#include <cmath>

namespace catchmap {
namespace {

// The acceleration at velocity v with the extra (gust) acceleration e.
void accel(const double* x, const double v[3], const double e[3], double a[3]) {
  const double k = x[6], g = x[7], k_mag = x[8], w0 = x[9], w1 = x[10], w2 = x[11];
  const double c = k * std::sqrt((v[0] * v[0] + v[2] * v[2]) + v[1] * v[1]);
  a[0] = (c * v[0] + 0.0) + e[0];
  a[1] = (c * v[1] + 0.0) + e[1];
  a[2] = (c * v[2] + g) + e[2];
  if (k_mag != 0.0) {
    a[0] = a[0] + k_mag * (w1 * v[2] - w2 * v[1]);
    a[1] = a[1] + k_mag * (w2 * v[0] - w0 * v[2]);
    a[2] = a[2] + k_mag * (w0 * v[1] - w1 * v[0]);
  }
}

}  // namespace

void fly(const double* x, int n, double dt, int turn, const std::uint8_t* on, double* out) {
  const double h = dt / 4, hh = 0.5 * h, h6 = h / 6.0, zero[3] = {0.0, 0.0, 0.0};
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
    accel(x, v, extra, row + 6);
    if (step == n) break;
    for (int s = 0; s < 4; s++) {
      double a1[3], a2[3], a3[3], a4[3], v2[3], v3[3], v4[3];
      accel(x, v, extra, a1);
      for (int i = 0; i < 3; i++) v2[i] = v[i] + hh * a1[i];
      accel(x, v2, extra, a2);
      for (int i = 0; i < 3; i++) v3[i] = v[i] + hh * a2[i];
      accel(x, v3, extra, a3);
      for (int i = 0; i < 3; i++) v4[i] = v[i] + h * a3[i];
      accel(x, v4, extra, a4);
      for (int i = 0; i < 3; i++) {
        p[i] = p[i] + h6 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        v[i] = v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
      }
    }
  }
}

}  // namespace catchmap
