// The ball's flight model: gravity, quadratic drag and Magnus lift of a constant spin. Its
// acceleration and RK4 step are written once (core/src/ball_math.hpp, compiled only into
// the core with its flags), used by the flight (flight.hpp) and the estimator.
#pragma once

namespace catchmap {

// A ball in air. The acceleration at velocity v is k |v| v + (0, 0, g) + magnus w x v.
struct BallModel {
  double k = 0.0;       // minus the drag per speed squared [1/m]
  double g = -9.81;     // a ball at rest's vertical acceleration: minus gravity [m/s^2]
  double magnus = 0.0;  // the Magnus coefficient per spin [-]; 0: no lift
  double w[3] = {0.0, 0.0, 0.0};  // the spin [rad/s]
};

}  // namespace catchmap
