// The ball model's acceleration and one RK4 step: private to the core, so that every copy
// of these inline functions is compiled with the core's flags (-ffp-contract=off: the
// operations in their written order).
#pragma once

#include <cmath>

#include "catchmap/ball.hpp"

namespace catchmap {

// The acceleration [m/s^2] at velocity v [m/s] with an extra acceleration e (a gust), into a.
inline void acceleration(const BallModel& m, const double v[3], const double e[3], double a[3]) {
  const double c = m.k * std::sqrt((v[0] * v[0] + v[2] * v[2]) + v[1] * v[1]);
  a[0] = (c * v[0] + 0.0) + e[0];
  a[1] = (c * v[1] + 0.0) + e[1];
  a[2] = (c * v[2] + m.g) + e[2];
  if (m.magnus != 0.0) {
    a[0] = a[0] + m.magnus * (m.w[1] * v[2] - m.w[2] * v[1]);
    a[1] = a[1] + m.magnus * (m.w[2] * v[0] - m.w[0] * v[2]);
    a[2] = a[2] + m.magnus * (m.w[0] * v[1] - m.w[1] * v[0]);
  }
}

// One classical RK4 step of length h [s] of position p and velocity v, in place.
inline void rk4_step(const BallModel& m, double h, const double e[3], double p[3], double v[3]) {
  const double hh = 0.5 * h, h6 = h / 6.0;
  double a1[3], a2[3], a3[3], a4[3], v2[3], v3[3], v4[3];
  acceleration(m, v, e, a1);
  for (int i = 0; i < 3; i++) v2[i] = v[i] + hh * a1[i];
  acceleration(m, v2, e, a2);
  for (int i = 0; i < 3; i++) v3[i] = v[i] + hh * a2[i];
  acceleration(m, v3, e, a3);
  for (int i = 0; i < 3; i++) v4[i] = v[i] + h * a3[i];
  acceleration(m, v4, e, a4);
  for (int i = 0; i < 3; i++) {
    p[i] = p[i] + h6 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
    v[i] = v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
  }
}

}  // namespace catchmap
