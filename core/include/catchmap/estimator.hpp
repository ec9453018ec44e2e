// The ball's state from triangulated positions: an extended Kalman filter of the flight
// model (ball.hpp), with gating, a lost track and a restart on a new path (a deflection).
//
// Real-time: everything is allocated at construction; update() and state_at() allocate
// nothing, throw nothing and take any input (a time that is not finite or goes back, a
// position or covariance that is missing, not finite or out of range).
#pragma once

#include <Eigen/Core>

#include "catchmap/ball.hpp"

namespace catchmap {

struct EstimatorConfig {
  double meas_sigma_m = 0.006;        // a position's sigma on each axis, without its own [m]
  double accel_sigma = 1.0;           // process noise: unmodelled acceleration [m/s^2]
  double init_speed_sigma = 12.0;     // the speed's prior at the first measurement [m/s]
  double confirm_speed_sigma = 0.45;  // confirmed once every velocity sigma is below [m/s]
  double gate = 16.3;                 // Mahalanobis^2 bound of a measurement (3 dof)
  double lost_after_s = 0.1;          // without a measurement this long the track ends [s]
  double max_predict_s = 0.5;         // the furthest ahead of its state it answers [s]
  double manoeuvre_s = 0.008;         // gated measurements in a row this long: a new path [s]
};

// A measured ball is within this of the world origin [m]; no faster than this between
// two samples, or on a new path [m/s]; a new path is fitted to at least this many.
inline constexpr double kMaxRangeM = 50.0;
inline constexpr double kMaxSpeedMps = 100.0;
inline constexpr int kManoeuvreSamples = 8;

class BallEstimator {
 public:
  // Unaligned, so that the estimator can live anywhere (a binding's object, an array).
  using Vec3 = Eigen::Matrix<double, 3, 1, Eigen::DontAlign>;
  using Mat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor | Eigen::DontAlign>;
  using Vec6 = Eigen::Matrix<double, 6, 1, Eigen::DontAlign>;
  using Mat6 = Eigen::Matrix<double, 6, 6, Eigen::RowMajor | Eigen::DontAlign>;
  // Gated measurements kept in a row; a longer run drops its older half (at 1 kHz a track
  // is lost after ~100).
  static constexpr int kMaxGated = 1024;

  // Throws std::invalid_argument where a setting is not positive (NaN included) or the
  // ball's model is not finite with k <= 0.
  BallEstimator(const EstimatorConfig& config, const BallModel& ball);

  // Forget the track.
  void reset();

  // Bring the filter to exposure time t [s] and fuse the position p [m] (nullptr: a lost
  // frame) with its covariance cov [m^2], 3 x 3 row-major (nullptr, or one that is not a
  // finite symmetric positive-definite matrix: meas_sigma_m on every axis). Returns
  // whether a measurement was taken (fused, or the start of a track or of a new path).
  bool update(double t, const double* p, const double* cov);

  // The state predicted to time t: p, v, a (9 values) into out. False (out untouched)
  // before confirmation, before the state's own time or more than max_predict_s after it.
  bool state_at(double t, double* out) const;

  bool tracking() const { return tracking_; }
  bool confirmed() const { return confirmed_; }
  double time() const { return t_; }                   // the state's time (NaN: none)
  double last_measurement() const { return t_meas_; }  // NaN: none
  double time_confirmed() const { return t_confirmed_; }
  long accepted() const { return accepted_; }
  long rejected() const { return rejected_; }
  long manoeuvres() const { return manoeuvres_; }
  const Vec6& state() const { return x_; }
  const Mat6& covariance() const { return P_; }

 private:
  enum class Fused { kFused, kGated, kNotFinite };
  void predict(double dt);
  Fused fuse(const Vec3& z, const Mat3& R);
  Mat3 noise(const double* cov) const;
  bool new_path();
  void start(double t, const Vec3& p, const Mat3& R);
  void check_lost(double t);

  EstimatorConfig config_;
  BallModel ball_;
  Mat3 isotropic_;
  bool tracking_ = false, confirmed_ = false;
  double t_, t_meas_, t_confirmed_;
  long accepted_ = 0, rejected_ = 0, manoeuvres_ = 0;
  Vec6 x_;
  Mat6 P_;
  // The gated measurements in a row: times, positions, covariances.
  int gated_ = 0;
  double gated_t_[kMaxGated];
  Vec3 gated_p_[kMaxGated];
  Mat3 gated_R_[kMaxGated];
};

}  // namespace catchmap
