#include "catchmap/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

namespace catchmap {
namespace {

// np.minimum(np.maximum(x, low), high): NaN passed on.
double clip(double x, double low, double high) {
  x = (x >= low || x != x) ? x : low;
  return (x <= high || x != x) ? x : high;
}

}  // namespace

SceneStep::SceneStep(const SceneLayout& layout, std::vector<double> gain,
                     std::vector<double> qd_max, std::vector<double> tau_max)
    : layout_(layout), gain_(std::move(gain)), qd_max_(std::move(qd_max)),
      tau_max_(std::move(tau_max)) {
  const std::size_t n = gain_.size();
  if (layout_.arm_act.size() != n || layout_.arm_dof.size() != n || qd_max_.size() != n ||
      tau_max_.size() != n)
    throw std::invalid_argument("SceneStep: one actuator, dof, gain and limit per arm joint");
  auto reach = [](std::size_t least, int index, std::size_t more) {
    if (index < 0) throw std::invalid_argument("SceneStep: an index below 0");
    return std::max(least, static_cast<std::size_t>(index) + more);
  };
  (void)reach(0, layout_.ball_body, 1);
  qvel_size_ = reach(0, layout_.ball_dof, 6);  // the ball's free joint: 6 dofs
  for (int dof : layout_.arm_dof) qvel_size_ = reach(qvel_size_, dof, 1);
  for (int act : layout_.arm_act) ctrl_size_ = reach(ctrl_size_, act, 1);
  for (int act : layout_.finger_act) ctrl_size_ = reach(ctrl_size_, act, 1);
  from_ = std::numeric_limits<double>::infinity();
  until_ = -from_;
}

void SceneStep::set_ball(double drag_force, double magnus_force, bool lift, const double gust[3],
                         double from, double until) {
  drag_ = drag_force, magnus_ = magnus_force, lift_ = lift;
  for (int i = 0; i < 3; i++) gust_[i] = gust[i];
  from_ = from, until_ = until;
}

void SceneStep::before(double t, const double* qvel, double* ctrl, double* xfrc,
                       const double* tau, const double* fingers, const double* force,
                       const double* extra) const {
  for (std::size_t j = 0; j < gain_.size(); j++) {
    const double v = qvel[layout_.arm_dof[j]], k = gain_[j], w = qd_max_[j], top = tau_max_[j];
    const double upper = clip(k * (w - v), -top, top), lower = clip(k * (-w - v), -top, top);
    ctrl[layout_.arm_act[j]] = clip(tau[j], lower, upper);
  }
  if (fingers != nullptr)
    for (std::size_t j = 0; j < layout_.finger_act.size(); j++)
      ctrl[layout_.finger_act[j]] = fingers[j];
  double f[3];
  if (force != nullptr) {
    for (int i = 0; i < 3; i++) f[i] = force[i];
  } else {
    const double* v = qvel + layout_.ball_dof;
    const double c = drag_ * std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int i = 0; i < 3; i++) f[i] = c * v[i];
    if (lift_) {
      const double* w = v + 3;
      f[0] += magnus_ * (w[1] * v[2] - w[2] * v[1]);
      f[1] += magnus_ * (w[2] * v[0] - w[0] * v[2]);
      f[2] += magnus_ * (w[0] * v[1] - w[1] * v[0]);
    }
    if (from_ <= t && t < until_)
      for (int i = 0; i < 3; i++) f[i] += gust_[i];
  }
  if (extra != nullptr)
    for (int i = 0; i < 3; i++) f[i] += extra[i];
  double* applied = xfrc + 6 * layout_.ball_body;
  for (int i = 0; i < 3; i++) applied[i] = f[i];
}

}  // namespace catchmap
