// The catching scene's own work around a physics step (MuJoCo's mj_step), on the arrays of
// its state, with no MuJoCo headers: the arm's actuators limited in torque and, like
// velocity-saturated servos, in speed; the finger targets; the free ball's drag, Magnus
// and gust forces. One implementation: the simulator's (catchmap.sim.simulation) and a
// C++ program's that drives MuJoCo's C API.
#pragma once

#include <cstddef>
#include <vector>

namespace catchmap {

// Where the arm, the fingers and the ball are in the physics' arrays (MuJoCo's: ctrl by
// actuator, qvel by degree of freedom, xfrc_applied by body, 6 values a body).
struct SceneLayout {
  std::vector<int> arm_act, arm_dof;  // the arm's actuators and joints' dofs, joint by joint
  std::vector<int> finger_act;        // the fingers' actuators
  int ball_body = 0, ball_dof = 0;    // the ball's body, and its free joint's first dof
};

class SceneStep {
 public:
  // gain: the envelope's slope [N m s/rad] (full torque up to where it meets the speed
  // limit), qd_max [rad/s], tau_max [N m]: one per arm joint. Throws std::invalid_argument
  // where the sizes disagree.
  SceneStep(const SceneLayout& layout, std::vector<double> gain, std::vector<double> qd_max,
            std::vector<double> tau_max);

  // This throw's ball: drag force over |v| v (-m k) and Magnus force over w x v (m k_M,
  // with lift: whether it has any); a gust's force [N] while from <= t < until [s].
  void set_ball(double drag_force, double magnus_force, bool lift, const double gust[3],
                double from, double until);

  // Before the physics' step at time t: the arm's controls (tau clipped to the envelope
  // at the arm's speeds; NaN passed on), the finger targets (nullptr: unchanged), the
  // ball's applied force: `force` where given (a replayed flight's), else the free ball's
  // own, plus `extra` where given (a shake). Allocates nothing, throws nothing.
  void before(double t, const double* qvel, double* ctrl, double* xfrc, const double* tau,
              const double* fingers, const double* force, const double* extra) const;

  std::size_t arm_joints() const { return gain_.size(); }
  std::size_t fingers() const { return layout_.finger_act.size(); }
  // The least sizes of the arrays before() indexes: qvel, ctrl, and bodies in xfrc.
  std::size_t qvel_size() const { return qvel_size_; }
  std::size_t ctrl_size() const { return ctrl_size_; }
  std::size_t bodies() const { return static_cast<std::size_t>(layout_.ball_body) + 1; }

 private:
  SceneLayout layout_;
  std::vector<double> gain_, qd_max_, tau_max_;
  double drag_ = 0.0, magnus_ = 0.0, gust_[3] = {0.0, 0.0, 0.0};
  double from_ = 0.0, until_ = 0.0;  // set to an empty window at construction
  bool lift_ = false;
  std::size_t qvel_size_ = 0, ctrl_size_ = 0;
};

}  // namespace catchmap
