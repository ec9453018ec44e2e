// The ball's flight: gravity, quadratic drag, Magnus lift, a gust and a deflection,
// integrated by RK4 with four substeps a sample. One implementation, used by the
// simulator (a generated throw's true flight) and by the rivals' flight predictor.
#pragma once

#include <cstdint>

#include "catchmap/ball.hpp"

namespace catchmap {

// The number of values in a flight's parameters `x` (see fly()).
inline constexpr int kFlightParams = 24;

// One flight, sampled every `dt` [s] for `n` steps after the first sample.
//
// x: p0 (3) [m], v0 (3) [m/s], -k_drag [1/m], -g [m/s^2], k_magnus, spin w (3) [rad/s],
//    gust (3) [m/s^2], deflection rotation (9, row-major); kFlightParams values.
// turn: the sample at which the velocity is turned by the rotation (-1: none).
// on: n + 1 flags, whether the gust blows at each sample.
// out: n + 1 rows of p, v, a (9 values each), written in place.
//
// Operations are in a fixed order (compiled with -ffp-contract=off), so the samples are
// the same bit for bit wherever it runs. Allocates nothing.
void fly(const double* x, int n, double dt, int turn, const std::uint8_t* on, double* out);

// Where a flight from (p, v) under `ball` first enters the sphere of `radius` [m] about
// `center`: RK4 steps of h [s] (at most `steps` of them, stopping where the ball falls
// below the floor, z < 0), then 30 bisections on the step's cubic Hermite curve.
// Writes (the time after the start [s], p (3), v (3)) into out and returns true; false
// where it does not enter (or starts inside). Allocates nothing.
bool first_entry(const BallModel& ball, const double p[3], const double v[3],
                 const double center[3], double radius, int steps, double h, double out[7]);

}  // namespace catchmap
