#include "catchmap/estimator.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ball_math.hpp"

namespace catchmap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kCalm[3] = {0.0, 0.0, 0.0};  // no extra acceleration

bool positive(double x) { return x > 0.0; }  // false for NaN too

}  // namespace

BallEstimator::BallEstimator(const EstimatorConfig& config, const BallModel& ball)
    : config_(config), ball_(ball) {
  const EstimatorConfig& c = config;
  if (!(positive(c.meas_sigma_m) && positive(c.accel_sigma) && positive(c.init_speed_sigma) &&
        positive(c.confirm_speed_sigma) && positive(c.gate) && positive(c.lost_after_s) &&
        positive(c.max_predict_s) && positive(c.manoeuvre_s)))
    throw std::invalid_argument("estimator settings must all be positive");
  const BallModel& b = ball;
  if (!(std::isfinite(b.g) && std::isfinite(b.magnus) && std::isfinite(b.w[0]) &&
        std::isfinite(b.w[1]) && std::isfinite(b.w[2]) && b.k <= 0.0 && std::isfinite(b.k)))
    throw std::invalid_argument("the ball's model must be finite, with drag k <= 0");
  isotropic_ = c.meas_sigma_m * c.meas_sigma_m * Mat3::Identity();
  reset();
}

void BallEstimator::reset() {
  tracking_ = confirmed_ = false;
  t_ = t_meas_ = t_confirmed_ = kNaN;
  accepted_ = rejected_ = manoeuvres_ = 0;
  x_.setConstant(kNaN);
  P_.setConstant(kNaN);
  gated_ = 0;
}

bool BallEstimator::update(double t, const double* p, const double* cov) {
  if (!std::isfinite(t) || (tracking_ && !(t > t_))) {
    ++rejected_;  // a stamp that is not finite or not after the state's
    return false;
  }
  bool seen = p != nullptr;
  for (int i = 0; seen && i < 3; i++) seen = std::isfinite(p[i]) && std::fabs(p[i]) <= kMaxRangeM;
  const Vec3 z = seen ? Vec3(p[0], p[1], p[2]) : Vec3::Zero();
  const Mat3 R = seen ? noise(cov) : isotropic_;
  if (!tracking_) {
    if (!seen) return false;
    start(t, z, R);
    return true;
  }
  if (seen && accepted_ < 3 &&
      !((z - x_.head<3>()).norm() / std::max(t - t_, 1e-6) <= kMaxSpeedMps)) {
    // Among the first samples, one that implies an impossible speed starts the track
    // anew: either it or the one before is an outlier.
    start(t, z, R);
    return true;
  }
  predict(t - t_);
  t_ = t;
  if (!seen) {
    check_lost(t);
    return false;
  }
  const Fused fused = fuse(z, R);
  if (fused == Fused::kGated) {
    ++rejected_;
    if (gated_ == kMaxGated) {  // keep the newer half
      const int half = gated_ / 2;
      std::copy(gated_t_ + half, gated_t_ + gated_, gated_t_);
      std::copy(gated_p_ + half, gated_p_ + gated_, gated_p_);
      std::copy(gated_R_ + half, gated_R_ + gated_, gated_R_);
      gated_ -= half;
    }
    gated_t_[gated_] = t, gated_p_[gated_] = z, gated_R_[gated_] = R;
    ++gated_;
    if (new_path()) return true;
    check_lost(t);
    return false;
  }
  gated_ = 0;
  if (fused == Fused::kNotFinite) {
    reset();  // never keep a state that is not finite
    return false;
  }
  t_meas_ = t;
  ++accepted_;
  const double speed_var = std::max({P_(3, 3), P_(4, 4), P_(5, 5)});
  if (!confirmed_ && std::sqrt(speed_var) < config_.confirm_speed_sigma) {
    confirmed_ = true;
    t_confirmed_ = t;
  }
  return true;
}

// The state by one RK4 step of the model; the covariance through the drag's
// linearization (the lift's is left out), with white acceleration noise.
void BallEstimator::predict(double dt) {
  if (!(dt > 0.0)) return;
  const double* v = x_.data() + 3;
  double speed = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(speed > 1e-9)) speed = 1e-9;
  Mat6 F = Mat6::Identity();
  for (int i = 0; i < 3; i++) {
    F(i, 3 + i) = dt;
    for (int j = 0; j < 3; j++)
      F(3 + i, 3 + j) += dt * (ball_.k * ((i == j ? speed : 0.0) + v[i] * v[j] / speed));
  }
  const double q = config_.accel_sigma * config_.accel_sigma;
  const double G[6] = {0.5 * dt * dt, 0.5 * dt * dt, 0.5 * dt * dt, dt, dt, dt};
  Mat6 Q = Mat6::Zero();  // q G G^T: each axis's position and velocity only
  for (int i = 0; i < 6; i++)
    for (int j = i % 3; j < 6; j += 3) Q(i, j) = q * G[i] * G[j];
  const Mat6 P = F * P_ * F.transpose() + Q;
  P_ = P;
  rk4_step(ball_, dt, kCalm, x_.data(), x_.data() + 3);
}

// The Kalman update with a position of covariance R, gated once the track has more than
// three measurements (the state unchanged where it is gated).
BallEstimator::Fused BallEstimator::fuse(const Vec3& z, const Mat3& R) {
  const double gate = accepted_ > 3 ? config_.gate : 0.0;
  const Eigen::Matrix3d S = P_.topLeftCorner<3, 3>() + R;
  const Eigen::LLT<Eigen::Matrix3d> llt(S);  // S's lower triangle
  if (llt.info() != Eigen::Success) return Fused::kNotFinite;
  const Vec3 y = z - x_.head<3>();
  if (gate > 0.0 && y.dot(llt.solve(y)) > gate) return Fused::kGated;
  const Eigen::Matrix<double, 3, 6> top = P_.topRows<3>();
  const Eigen::Matrix<double, 6, 3> K = llt.solve(top).transpose();
  x_ += K * y;
  const Mat6 P = P_ - K * top;
  P_ = 0.5 * (P + P.transpose());
  return x_.allFinite() && P_.allFinite() ? Fused::kFused : Fused::kNotFinite;
}

// cov where it is a covariance (finite, symmetric, positive definite by its leading
// minors), else the isotropic bound.
BallEstimator::Mat3 BallEstimator::noise(const double* cov) const {
  if (cov == nullptr) return isotropic_;
  const double a = cov[0], b = cov[1], c = cov[2], d = cov[3], e = cov[4], f = cov[5];
  const double g = cov[6], h = cov[7], i = cov[8];
  const double minor = a * e - b * d;
  const double det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g);
  const double tol = 1e-9 * (std::fabs(a) + std::fabs(e) + std::fabs(i));
  const bool symmetric =
      std::fabs(b - d) <= tol && std::fabs(c - g) <= tol && std::fabs(f - h) <= tol;
  if (symmetric && a > 0 && minor > 0 && det > 0 && std::isfinite(det + a + e + i))
    return Eigen::Map<const Mat3>(cov);
  return isotropic_;
}

// Restart from the gated measurements in a row where they are a flight of their own
// (over manoeuvre_s, at least kManoeuvreSamples): position and velocity at the last one
// by least squares under gravity, their covariance from the fit with the run's mean
// measurement covariance. Where they are not one flight, the older half is dropped.
bool BallEstimator::new_path() {
  const int n = gated_;
  if (n < kManoeuvreSamples || gated_t_[n - 1] - gated_t_[0] < config_.manoeuvre_s) return false;
  const double t_end = gated_t_[n - 1];
  auto height = [&](int k) {  // the measurement less the fall since t_end
    const double t = gated_t_[k] - t_end;
    Vec3 y = gated_p_[k];
    y.z() -= 0.5 * t * t * ball_.g;
    return y;
  };
  double t_mean = 0.0;
  Vec3 y_mean = Vec3::Zero();
  for (int k = 0; k < n; k++) t_mean += gated_t_[k] - t_end, y_mean += height(k);
  t_mean /= n, y_mean /= n;
  double stt = 0.0;
  Vec3 sty = Vec3::Zero();
  for (int k = 0; k < n; k++) {
    const double dt = gated_t_[k] - t_end - t_mean;
    stt += dt * dt, sty += dt * (height(k) - y_mean);
  }
  const Vec3 v = sty / stt, p = y_mean - v * t_mean;
  double residual = 0.0;
  for (int k = 0; k < n; k++)
    residual += (p + v * (gated_t_[k] - t_end) - height(k)).squaredNorm();
  const double rms = std::sqrt(residual / (3.0 * n)), speed = v.norm();
  if (!(rms <= 3.0 * config_.meas_sigma_m && speed >= 1.0 && speed <= kMaxSpeedMps)) {
    const int half = n / 2;  // not one flight: outliers; keep looking
    std::copy(gated_t_ + half, gated_t_ + n, gated_t_);
    std::copy(gated_p_ + half, gated_p_ + n, gated_p_);
    std::copy(gated_R_ + half, gated_R_ + n, gated_R_);
    gated_ = n - half;
    return false;
  }
  Mat3 R = Mat3::Zero();
  for (int k = 0; k < n; k++) R += gated_R_[k];
  R /= n;
  // (A^T A)^-1 of the fit's design [1, t]: in the centred sums.
  const double c00 = 1.0 / n + t_mean * t_mean / stt, c01 = -t_mean / stt, c11 = 1.0 / stt;
  x_ << p, v;
  P_ << c00 * R, c01 * R, c01 * R, c11 * R;
  t_ = t_meas_ = t_end;
  ++manoeuvres_;
  gated_ = 0;
  return true;
}

void BallEstimator::start(double t, const Vec3& p, const Mat3& R) {
  x_ << p, Vec3::Zero();
  P_.setZero();
  P_.topLeftCorner<3, 3>() = R;
  P_.bottomRightCorner<3, 3>() =
      config_.init_speed_sigma * config_.init_speed_sigma * Mat3::Identity();
  t_ = t_meas_ = t;
  tracking_ = true;
  accepted_ = 1;
}

void BallEstimator::check_lost(double t) {
  if (t - t_meas_ > config_.lost_after_s) reset();
}

bool BallEstimator::state_at(double t, double* out) const {
  if (!tracking_ || !confirmed_) return false;
  const double dt = t - t_;
  if (!(-1e-9 <= dt && dt <= config_.max_predict_s)) return false;
  double p[3] = {x_[0], x_[1], x_[2]}, v[3] = {x_[3], x_[4], x_[5]};
  if (dt > 0.0)
    for (int s = 0; s < 2; s++) rk4_step(ball_, dt / 2, kCalm, p, v);
  acceleration(ball_, v, kCalm, out + 6);
  for (int i = 0; i < 3; i++) out[i] = p[i], out[3 + i] = v[i];
  return true;
}

}  // namespace catchmap
