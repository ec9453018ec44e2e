#include "catchmap/flight.hpp"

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

}  // namespace catchmap
