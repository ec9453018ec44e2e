// The core's ball filter without Python: a noisy drag-free flight with lost frames,
// outliers, inputs no sensor should give and a deflection, fed to catchmap::BallEstimator
// while every heap allocation is counted (the program's own malloc, over glibc's). It must
// allocate nothing, follow the deflection and end within a centimetre of the ball; one
// JSON line. Built by CMake on its own; the Python tests build and run it too. (The count
// needs glibc, whose malloc it wraps.)
#include <catchmap/estimator.hpp>

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <random>

extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);

namespace {
long allocations = 0;
bool counting = false;
}  // namespace

extern "C" void* malloc(std::size_t size) {
  if (counting) ++allocations;
  return __libc_malloc(size);
}
extern "C" void* calloc(std::size_t n, std::size_t size) {
  if (counting) ++allocations;
  return __libc_calloc(n, size);
}
extern "C" void* realloc(void* p, std::size_t size) {
  if (counting) ++allocations;
  return __libc_realloc(p, size);
}

int main() {
  constexpr double g = 9.81, dt = 1e-3, nan = std::numeric_limits<double>::quiet_NaN();
  catchmap::BallModel ball;  // gravity only
  catchmap::BallEstimator estimator(catchmap::EstimatorConfig{}, ball);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.003);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  double p[3] = {3.0, 0.2, 1.0}, v[3] = {-6.0, 0.1, 3.0}, out[9] = {};
  const double cov[9] = {4e-6, 0, 0, 0, 9e-6, 0, 0, 0, 5e-6}, bad_cov[9] = {nan};
  long updates = 0, answers = 0;
  counting = true;
  for (int k = 0; k <= 500; k++) {
    const double t = k * dt;
    if (k == 300) v[0] = 4.0, v[1] = 1.5;  // a deflection
    double z[3];
    for (int i = 0; i < 3; i++) z[i] = p[i] + noise(rng);
    const double roll = uniform(rng);
    if (roll < 0.03) z[0] += 0.3;  // an outlier
    const double* seen = roll > 0.97 ? nullptr : z;  // a lost frame
    estimator.update(t, seen, k % 2 ? cov : (k % 5 ? nullptr : bad_cov));
    estimator.update(t, z, cov);  // the same time again: refused
    estimator.update(nan, z, nullptr);
    updates += 3;
    answers += estimator.state_at(t + 0.002, out);
    for (int i = 0; i < 3; i++) p[i] += v[i] * dt + (i == 2 ? -0.5 * g * dt * dt : 0.0);
    v[2] -= g * dt;
  }
  counting = false;
  double error = 0.0;
  estimator.state_at(0.501, out);  // p is now the ball at 0.501 s
  for (int i = 0; i < 3; i++) error += (out[i] - p[i]) * (out[i] - p[i]);
  error = std::sqrt(error);
  const bool ok = allocations == 0 && estimator.manoeuvres() == 1 && error < 0.01;
  std::printf(
      "{\"success\": %s, \"updates\": %ld, \"answers\": %ld, \"allocations\": %ld, "
      "\"manoeuvres\": %ld, \"error_m\": %.3g}\n",
      ok ? "true" : "false", updates, answers, allocations, estimator.manoeuvres(), error);
  return ok ? 0 : 1;
}
