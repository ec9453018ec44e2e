// catchmap._core: the real-time core's Python binding (nanobind). Thin: each function
// checks its arrays' shapes and calls the core, which allocates nothing.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include "catchmap/estimator.hpp"
#include "catchmap/flight.hpp"
#include "catchmap/scene.hpp"

namespace nb = nanobind;

namespace {

using Params = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Flags = nb::ndarray<const std::uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Rows = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Vec = nb::ndarray<const double, nb::shape<3>, nb::c_contig, nb::device::cpu>;
using Cov = nb::ndarray<const double, nb::shape<3, 3>, nb::c_contig, nb::device::cpu>;
using Out9 = nb::ndarray<double, nb::shape<9>, nb::c_contig, nb::device::cpu>;
using Array = nb::ndarray<nb::numpy, double>;
using Doubles = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using State = nb::ndarray<double, nb::c_contig, nb::device::cpu>;

void fly(Params x, int n, double dt, int turn, Flags on, Rows out) {
  const auto samples = static_cast<std::size_t>(n) + 1;
  if (n < 0 || x.shape(0) != catchmap::kFlightParams || on.shape(0) != samples ||
      out.shape(0) != samples || out.shape(1) != 9)
    throw nb::value_error(("fly: x needs " + std::to_string(catchmap::kFlightParams) +
                           " values, on n + 1 flags, out (n + 1, 9) rows")
                              .c_str());
  catchmap::fly(x.data(), n, dt, turn, on.data(), out.data());
}

using Model = nb::ndarray<const double, nb::shape<6>, nb::c_contig, nb::device::cpu>;
using Out7 = nb::ndarray<double, nb::shape<7>, nb::c_contig, nb::device::cpu>;

bool first_entry(Model model, Vec p, Vec v, Vec center, double radius, int steps, double h,
                 Out7 out) {
  const double* m = model.data();
  const catchmap::BallModel ball{m[0], m[1], m[2], {m[3], m[4], m[5]}};
  return catchmap::first_entry(ball, p.data(), v.data(), center.data(), radius, steps, h,
                               out.data());
}

// A copy of n doubles as a NumPy array of the given shape (owned by Python).
Array copy_of(const double* data, std::initializer_list<std::size_t> shape) {
  std::size_t size = 1;
  for (auto s : shape) size *= s;
  auto* values = new double[size];
  std::copy(data, data + size, values);
  nb::capsule owner(values, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return Array(values, shape, owner);
}

void bind_estimator(nb::module_& m) {
  using catchmap::BallEstimator;
  nb::class_<BallEstimator>(m, "BallEstimator",
                            "The ball's extended Kalman filter (catchmap/estimator.hpp).")
      .def(
          "__init__",
          [](BallEstimator* self, nb::tuple settings, nb::tuple ball) {
            if (settings.size() != 8 || ball.size() != 6)
              throw nb::value_error("BallEstimator: 8 settings and 6 ball values");
            catchmap::EstimatorConfig c;
            double* fields[] = {&c.meas_sigma_m,        &c.accel_sigma, &c.init_speed_sigma,
                                &c.confirm_speed_sigma, &c.gate,        &c.lost_after_s,
                                &c.max_predict_s,       &c.manoeuvre_s};
            for (std::size_t i = 0; i < 8; i++) *fields[i] = nb::cast<double>(settings[i]);
            catchmap::BallModel b;
            double* values[] = {&b.k, &b.g, &b.magnus, b.w, b.w + 1, b.w + 2};
            for (std::size_t i = 0; i < 6; i++) *values[i] = nb::cast<double>(ball[i]);
            new (self) BallEstimator(c, b);
          },
          nb::arg("settings"), nb::arg("ball"),
          "settings: the EstimatorConfig's 8 values in its order; ball: k, g, magnus, spin.")
      .def(nb::init<const BallEstimator&>(), nb::arg("other"), "A copy, its track included.")
      .def("reset", &BallEstimator::reset)
      .def(
          "update",
          [](BallEstimator& e, double t, nb::handle p, nb::handle cov) {
            const double* pp = p.is_none() ? nullptr : nb::cast<Vec>(p, false).data();
            const double* cc = cov.is_none() ? nullptr : nb::cast<Cov>(cov, false).data();
            return e.update(t, pp, cc);
          },
          nb::arg("t"), nb::arg("p").none(), nb::arg("cov").none(),
          "Fuse a position (None: a lost frame) at exposure time t; whether it was taken.")
      .def(
          "state_at",
          [](const BallEstimator& e, double t, Out9 out) { return e.state_at(t, out.data()); },
          nb::arg("t"), nb::arg("out").noconvert(),
          "p, v, a at time t into out (9 values); False where it cannot answer.")
      .def_prop_ro("tracking", &BallEstimator::tracking)
      .def_prop_ro("confirmed", &BallEstimator::confirmed)
      .def_prop_ro("time", &BallEstimator::time)
      .def_prop_ro("last_measurement", &BallEstimator::last_measurement)
      .def_prop_ro("time_confirmed", &BallEstimator::time_confirmed)
      .def_prop_ro("accepted", &BallEstimator::accepted)
      .def_prop_ro("rejected", &BallEstimator::rejected)
      .def_prop_ro("manoeuvres", &BallEstimator::manoeuvres)
      // Copies, owned by their arrays (not views into the estimator).
      .def_prop_ro(
          "state", [](const BallEstimator& e) { return copy_of(e.state().data(), {6}); },
          nb::rv_policy::automatic)
      .def_prop_ro(
          "covariance",
          [](const BallEstimator& e) { return copy_of(e.covariance().data(), {6, 6}); },
          nb::rv_policy::automatic);
}

// A Python value as an optional array of n doubles: nullptr for None.
const double* optional(nb::handle value, std::size_t n, const char* name) {
  if (value.is_none()) return nullptr;
  Doubles a;
  if (!nb::try_cast(value, a, false) || a.shape(0) != n)
    throw nb::type_error((std::string(name) + ": a contiguous float64 array of " +
                          std::to_string(n) + " or None")
                             .c_str());
  return a.data();
}

void bind_scene(nb::module_& m) {
  using catchmap::SceneStep;
  nb::class_<SceneStep>(m, "SceneStep",
                        "The scene's work around mj_step (catchmap/scene.hpp), on mjData's arrays.")
      .def(
          "__init__",
          [](SceneStep* self, std::vector<int> arm_act, std::vector<int> arm_dof,
             std::vector<int> finger_act, int ball_body, int ball_dof, std::vector<double> gain,
             std::vector<double> qd_max, std::vector<double> tau_max) {
            catchmap::SceneLayout layout{arm_act, arm_dof, finger_act, ball_body, ball_dof};
            new (self) SceneStep(layout, gain, qd_max, tau_max);
          },
          nb::arg("arm_act"), nb::arg("arm_dof"), nb::arg("finger_act"), nb::arg("ball_body"),
          nb::arg("ball_dof"), nb::arg("gain"), nb::arg("qd_max"), nb::arg("tau_max"))
      .def(
          "set_ball",
          [](SceneStep& s, double drag, double magnus, bool lift, Vec gust, double from,
             double until) { s.set_ball(drag, magnus, lift, gust.data(), from, until); },
          nb::arg("drag_force"), nb::arg("magnus_force"), nb::arg("lift"),
          nb::arg("gust").noconvert(), nb::arg("from_s"), nb::arg("until_s"))
      .def(
          "before",
          [](const SceneStep& s, double t, State qvel, State ctrl, State xfrc, nb::handle tau,
             nb::handle fingers, nb::handle force, nb::handle extra) {
            // The state's arrays are mjData's own, written in place: their sizes checked.
            if (qvel.size() < s.qvel_size() || ctrl.size() < s.ctrl_size() ||
                xfrc.size() < 6 * s.bodies())
              throw nb::value_error("before: qvel, ctrl or xfrc too small for the scene");
            const std::size_t n = s.arm_joints(), m = s.fingers();
            const double* tau_p = optional(tau, n, "tau");
            if (tau_p == nullptr) throw nb::type_error("tau: an array, not None");
            s.before(t, qvel.data(), ctrl.data(), xfrc.data(), tau_p,
                     optional(fingers, m, "fingers"), optional(force, 3, "force"),
                     optional(extra, 3, "extra"));
          },
          nb::arg("t"), nb::arg("qvel").noconvert(), nb::arg("ctrl").noconvert(),
          nb::arg("xfrc").noconvert(), nb::arg("tau"), nb::arg("fingers").none(),
          nb::arg("force").none(), nb::arg("extra").none(),
          "Controls and the ball's force into ctrl and xfrc (mjData's), before mj_step.");
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "catchmap's real-time core (C++), bound by nanobind";
  // Arrays are taken as they are (noconvert): a wrong dtype or layout is a TypeError, never
  // a silent copy that would leave the caller's `out` unwritten.
  m.def("fly", &fly, nb::arg("x").noconvert(), nb::arg("n"), nb::arg("dt"), nb::arg("turn"),
        nb::arg("on").noconvert(), nb::arg("out").noconvert(),
        nb::call_guard<nb::gil_scoped_release>(),
        "One ball flight into `out`, (n + 1, 9) rows of p, v, a (catchmap/flight.hpp).");
  m.def("first_entry", &first_entry, nb::arg("ball").noconvert(), nb::arg("p").noconvert(),
        nb::arg("v").noconvert(), nb::arg("center").noconvert(), nb::arg("radius"),
        nb::arg("steps"), nb::arg("h"), nb::arg("out").noconvert(),
        "Where a flight first enters a sphere: (t, p, v) into out (catchmap/flight.hpp).");
  bind_estimator(m);
  bind_scene(m);
}
