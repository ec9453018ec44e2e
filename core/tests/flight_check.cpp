// The core without Python: a drag-free throw flown by catchmap::fly against the parabola
// it must be (RK4 is exact on it), printed as one JSON line. Built by CMake on its own
// (`cmake -S . -B build && cmake --build build && ctest --test-dir build`); the Python
// tests build and run it too.
#include <catchmap/flight.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

int main() {
  constexpr int n = 800;
  constexpr double dt = 1e-3, g = 9.81;
  const double p0[3] = {3.0, 0.2, 1.5}, v0[3] = {-8.0, 0.5, 3.0};
  double x[catchmap::kFlightParams] = {};
  for (int i = 0; i < 3; i++) x[i] = p0[i], x[3 + i] = v0[i];
  x[7] = -g;                                  // no drag, no spin, no gust
  x[15] = x[19] = x[23] = 1.0;                // the deflection's rotation: none
  std::vector<std::uint8_t> on(n + 1, 0);
  std::vector<double> out(9 * (n + 1));
  catchmap::fly(x, n, dt, -1, on.data(), out.data());
  double worst = 0.0;
  for (int k = 0; k <= n; k++) {
    const double t = k * dt;
    for (int i = 0; i < 3; i++) {
      const double a = i == 2 ? -g : 0.0;
      worst = std::fmax(worst, std::fabs(out[9 * k + i] - (p0[i] + v0[i] * t + 0.5 * a * t * t)));
      worst = std::fmax(worst, std::fabs(out[9 * k + 3 + i] - (v0[i] + a * t)));
    }
  }
  const bool ok = worst < 1e-12;
  std::printf("{\"success\": %s, \"samples\": %d, \"max_error_m\": %.3g}\n", ok ? "true" : "false",
              n + 1, worst);
  return ok ? 0 : 1;
}
