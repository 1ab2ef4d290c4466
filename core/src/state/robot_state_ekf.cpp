#include "usard/core/state/robot_state_ekf.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace usard::state {
namespace {

double wrap(double a) noexcept {
  return std::remainder(a, 2.0 * std::numbers::pi);
}

bool isAngle(int index) noexcept {
  return index == kRoll || index == kPitch || index == kYaw;
}

/// The motion model over dt with the gyro reading held: the angular rate is
/// gyro - bias, Euler angles follow it, the position follows the body
/// velocity rotated into the map frame; velocity and bias stay. Without a
/// gyro reading the angular rate is the state's own, and it stays.
StateVector move(const StateVector& x, const Eigen::Vector3d& gyro, double dt, double compass_decay,
                 bool use_gyro) noexcept {
  StateVector n = x;
  n[kCompassBias] = x[kCompassBias] * compass_decay;
  const Eigen::Vector3d w = use_gyro ? Eigen::Vector3d(gyro - x.segment<3>(kBx)) : Eigen::Vector3d(x.segment<3>(kWx));
  n.segment<3>(kWx) = w;
  const double sr = std::sin(x[kRoll]), cr = std::cos(x[kRoll]);
  const double sp = std::sin(x[kPitch]), cp = std::cos(x[kPitch]);
  const double sy = std::sin(x[kYaw]), cy = std::cos(x[kYaw]);
  const double cp_safe = std::fabs(cp) < 1e-3 ? std::copysign(1e-3, cp) : cp;
  n[kRoll] = wrap(x[kRoll] + (w.x() + sr * sp / cp_safe * w.y() + cr * sp / cp_safe * w.z()) * dt);
  n[kPitch] = wrap(x[kPitch] + (cr * w.y() - sr * w.z()) * dt);
  n[kYaw] = wrap(x[kYaw] + (sr / cp_safe * w.y() + cr / cp_safe * w.z()) * dt);
  Eigen::Matrix3d r;
  r << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  n.segment<3>(kX) += r * x.segment<3>(kVx) * dt;
  return n;
}

template <int Rows>
using Vec = Eigen::Matrix<double, Rows, 1>;
template <int Rows>
using Mat = Eigen::Matrix<double, Rows, Rows>;

}  // namespace

RobotStateEkf::RobotStateEkf(const EkfOptions& options) : options_(options) {
  reset(0.0, 0.0, 0.0, 0.0);
}

void RobotStateEkf::reset(double time_s, double x, double y, double yaw) noexcept {
  x_.setZero();
  x_[kX] = x;
  x_[kY] = y;
  x_[kYaw] = wrap(yaw);
  p_.setZero();
  const auto sq = [](double v) { return v * v; };
  for (int i : {kX, kY, kZ}) p_(i, i) = sq(options_.initial_position_sigma);
  for (int i : {kRoll, kPitch}) p_(i, i) = sq(options_.initial_angle_sigma);
  p_(kYaw, kYaw) = sq(options_.initial_yaw_sigma);
  for (int i : {kVx, kVy, kVz}) p_(i, i) = sq(options_.initial_velocity_sigma);
  for (int i : {kWx, kWy, kWz}) p_(i, i) = sq(options_.gyro_noise);
  for (int i : {kBx, kBy, kBz}) p_(i, i) = sq(options_.initial_bias_sigma);
  // The compass's offset to the map frame is learnt at the start, where its
  // error is whatever the place's is: the process's own spread.
  p_(kCompassBias, kCompassBias) = sq(options_.compass_bias_sigma);
  gyro_.setZero();
  gyro_time_ = -1e300;
  gyro_used_ = false;
  time_ = time_s;
  started_ = true;
  restartHistory();
}

void RobotStateEkf::restartHistory() noexcept {
  history_size_ = 0;
  history_head_ = 0;
  start_valid_ = true;
  x_start_ = x_;
  p_start_ = p_;
  gyro_start_ = gyro_;
  gyro_time_start_ = gyro_time_;
  time_start_ = time_;
}

void RobotStateEkf::reanchor(double time_s, double x, double y, double yaw,
                             const Eigen::Matrix3d& covariance) noexcept {
  if (!started_ || !std::isfinite(time_s) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(yaw)) return;
  predictTo(time_s);
  x_[kX] = x;
  x_[kY] = y;
  x_[kYaw] = wrap(yaw);
  const int idx[3] = {kX, kY, kYaw};
  for (int i : idx) {
    p_.row(i).setZero();
    p_.col(i).setZero();
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) p_(idx[i], idx[j]) = covariance(i, j);
  // The history was filtered from the pose given up on: start it afresh.
  restartHistory();
}

void RobotStateEkf::predictTo(double time_s) noexcept {
  double remaining = time_s - time_;
  if (!(remaining > 0.0)) return;
  // Steps of at most 20 ms keep the linearisation good through a gap.
  const int steps = std::max(1, static_cast<int>(std::ceil(remaining / 0.02)));
  const double dt = remaining / steps;
  constexpr double kH = 1e-6;
  for (int s = 0; s < steps; ++s) {
    // The compass error decays towards zero over its correlation time.
    const double decay =
        options_.compass_bias_sigma > 0.0 ? std::exp(-dt / std::max(options_.compass_bias_time_s, 1e-3)) : 1.0;
    // The held reading, while it is fresh; the rate state after that.
    const bool use_gyro = time_ + (s + 0.5) * dt - gyro_time_ <= options_.gyro_timeout_s;
    gyro_used_ = use_gyro;
    const StateVector next = move(x_, gyro_, dt, decay, use_gyro);
    StateCovariance f;
    for (int j = 0; j < kStateSize; ++j) {
      StateVector plus = x_, minus = x_;
      plus[j] += kH;
      minus[j] -= kH;
      StateVector d = move(plus, gyro_, dt, decay, use_gyro) - move(minus, gyro_, dt, decay, use_gyro);
      for (int i : {kRoll, kPitch, kYaw}) d[i] = wrap(d[i]);
      f.col(j) = d / (2.0 * kH);
    }
    StateCovariance q = StateCovariance::Zero();
    if (use_gyro) {
      Eigen::Matrix<double, kStateSize, 3> g;
      for (int j = 0; j < 3; ++j) {
        Eigen::Vector3d plus = gyro_, minus = gyro_;
        plus[j] += kH;
        minus[j] -= kH;
        StateVector d = move(x_, plus, dt, decay, true) - move(x_, minus, dt, decay, true);
        for (int i : {kRoll, kPitch, kYaw}) d[i] = wrap(d[i]);
        g.col(j) = d / (2.0 * kH);
      }
      q = options_.gyro_noise * options_.gyro_noise * g * g.transpose();
    } else {
      for (int i : {kWx, kWy, kWz}) q(i, i) += options_.angular_rate_walk * options_.angular_rate_walk * dt;
    }
    for (int i : {kVx, kVy, kVz}) q(i, i) += options_.velocity_walk * options_.velocity_walk * dt;
    for (int i : {kBx, kBy, kBz}) q(i, i) += options_.gyro_bias_walk * options_.gyro_bias_walk * dt;
    const double sb = options_.compass_bias_sigma;
    q(kCompassBias, kCompassBias) += sb * sb * (1.0 - decay * decay);
    p_ = f * p_ * f.transpose() + q;
    p_ = 0.5 * (p_ + p_.transpose());
    x_ = next;
  }
  time_ = time_s;
}

bool RobotStateEkf::update(MeasurementKind kind, const double* z, const int* indices, int rows,
                           const Eigen::Matrix3d& r, const int* also) noexcept {
  UpdateCounters scratch;
  auto& counter = counting_ ? counters_[static_cast<std::size_t>(kind)] : scratch;
  // Innovation, its covariance and the gain for `rows` selected states.
  const auto run = [&](auto rows_tag) -> bool {
    constexpr int kRows = decltype(rows_tag)::value;
    Vec<kRows> y;
    Mat<kRows> s;
    Eigen::Matrix<double, kRows, kStateSize> h = Eigen::Matrix<double, kRows, kStateSize>::Zero();
    for (int i = 0; i < kRows; ++i) {
      h(i, indices[i]) = 1.0;
      y[i] = z[i] - x_[indices[i]];
      if (also != nullptr && also[i] >= 0) {
        h(i, also[i]) = 1.0;
        y[i] -= x_[also[i]];
      }
      if (isAngle(indices[i])) y[i] = wrap(y[i]);
    }
    s = h * p_ * h.transpose() + r.topLeftCorner<kRows, kRows>();
    const Eigen::LDLT<Mat<kRows>> ldlt(s);
    if (ldlt.info() != Eigen::Success || !y.allFinite()) {
      ++counter.gated;
      return false;
    }
    const double chi2 = y.dot(ldlt.solve(y));
    if (!(chi2 <= options_.gate[static_cast<std::size_t>(kRows - 1)])) {
      ++counter.gated;
      return false;
    }
    const Eigen::Matrix<double, kStateSize, kRows> k = p_ * h.transpose() * ldlt.solve(Mat<kRows>::Identity());
    x_ += k * y;
    for (int i : {kRoll, kPitch, kYaw}) x_[i] = wrap(x_[i]);
    const StateCovariance i_kh = StateCovariance::Identity() - k * h;
    p_ = i_kh * p_ * i_kh.transpose() + k * r.topLeftCorner<kRows, kRows>() * k.transpose();  // Joseph form
    p_ = 0.5 * (p_ + p_.transpose());
    ++counter.applied;
    return true;
  };
  switch (rows) {
    case 1: return run(std::integral_constant<int, 1>{});
    case 2: return run(std::integral_constant<int, 2>{});
    default: return run(std::integral_constant<int, 3>{});
  }
}

void RobotStateEkf::apply(Measurement& m, bool count) noexcept {
  counting_ = count;
  predictTo(m.time_s);
  const auto& v = m.values;
  switch (m.kind) {
    case MeasurementKind::kImu: {
      // The gyro drives the prediction from this sample on, for at most
      // gyro_timeout_s. Coming back after a gap, the rate state is where the
      // wheels left it: the gyro takes over at once.
      gyro_ = {v[0], v[1], v[2]};
      gyro_time_ = m.time_s;
      const double z[2] = {v[3], v[4]};
      const int idx[2] = {kRoll, kPitch};
      Eigen::Matrix3d r = Eigen::Matrix3d::Zero();
      r(0, 0) = r(1, 1) = m.covariance(0, 0);
      (void)update(m.kind, z, idx, 2, r);
      break;
    }
    case MeasurementKind::kWheels: {
      const double zv[3] = {v[0], 0.0, 0.0};
      const int iv[3] = {kVx, kVy, kVz};
      Eigen::Matrix3d r = Eigen::Matrix3d::Identity() * m.covariance(0, 0);
      (void)update(m.kind, zv, iv, 3, r);
      const double zw[1] = {v[1]};
      const int iw[1] = {kWz};
      Eigen::Matrix3d rw = Eigen::Matrix3d::Zero();
      rw(0, 0) = m.covariance(1, 1);
      (void)update(m.kind, zw, iw, 1, rw);
      break;
    }
    case MeasurementKind::kCompass: {
      if (!(std::fabs(v[1] - 1.0) <= options_.max_field_deviation)) {
        if (counting_) ++counters_[static_cast<std::size_t>(m.kind)].disturbed;
        break;
      }
      // The reading is the yaw plus the compass's slowly varying error.
      const double z[1] = {v[0]};
      const int idx[1] = {kYaw};
      const int also[1] = {kCompassBias};
      (void)update(m.kind, z, idx, 1, m.covariance, also);
      break;
    }
    case MeasurementKind::kSlamPose: {
      const double z[3] = {v[0], v[1], v[2]};
      const int idx[3] = {kX, kY, kYaw};
      (void)update(m.kind, z, idx, 3, m.covariance);
      break;
    }
    case MeasurementKind::kCount: break;
  }
  m.x_after = x_;
  m.p_after = p_;
  m.gyro_after = gyro_;
  m.gyro_time_after = gyro_time_;
  counting_ = true;
}

void RobotStateEkf::dropOldest() noexcept {
  history_head_ = (history_head_ + 1) % kHistory;
  --history_size_;
  start_valid_ = false;
}

void RobotStateEkf::add(const Measurement& incoming) noexcept {
  auto& counter = counters_[static_cast<std::size_t>(incoming.kind)];
  if (!started_ || !std::isfinite(incoming.time_s) || incoming.time_s < time_start_) {
    ++counter.too_late;
    return;
  }
  // Forget what is older than the history window, keeping one entry as the
  // state to re-filter from.
  while (history_size_ > 1 && entry(1).time_s < time_ - options_.history_s) dropOldest();
  if (history_size_ == kHistory) dropOldest();
  if (incoming.time_s >= time_) {
    Measurement& slot = entry(history_size_++);
    slot = incoming;
    apply(slot, true);
    return;
  }
  // Late: find where it belongs, restore the state before it and re-filter.
  std::size_t at = history_size_;
  while (at > 0 && entry(at - 1).time_s > incoming.time_s) --at;
  if (at == 0 && !start_valid_) {
    ++counter.too_late;
    return;
  }
  if (at == 0) {
    x_ = x_start_;
    p_ = p_start_;
    gyro_ = gyro_start_;
    gyro_time_ = gyro_time_start_;
    time_ = time_start_;
  } else {
    const Measurement& before = entry(at - 1);
    x_ = before.x_after;
    p_ = before.p_after;
    gyro_ = before.gyro_after;
    gyro_time_ = before.gyro_time_after;
    time_ = before.time_s;
  }
  for (std::size_t i = history_size_; i > at; --i) entry(i) = entry(i - 1);
  entry(at) = incoming;
  ++history_size_;
  ++counter.refiltered;
  // Re-filter in time order; only the late measurement is counted again.
  for (std::size_t i = at; i < history_size_; ++i) apply(entry(i), i == at);
}

void RobotStateEkf::addImu(double time_s, const Eigen::Vector3d& gyro, double roll, double pitch,
                           double attitude_sigma) noexcept {
  Measurement m;
  m.kind = MeasurementKind::kImu;
  m.time_s = time_s;
  m.values = {gyro.x(), gyro.y(), gyro.z(), roll, pitch, 0.0};
  m.covariance(0, 0) = attitude_sigma * attitude_sigma;
  add(m);
}

void RobotStateEkf::addWheels(double time_s, double forward_speed, double yaw_rate, double speed_sigma,
                              double yaw_rate_sigma) noexcept {
  Measurement m;
  m.kind = MeasurementKind::kWheels;
  m.time_s = time_s;
  m.values = {forward_speed, yaw_rate, 0.0, 0.0, 0.0, 0.0};
  m.covariance(0, 0) = speed_sigma * speed_sigma;
  m.covariance(1, 1) = yaw_rate_sigma * yaw_rate_sigma;
  add(m);
}

void RobotStateEkf::addCompass(double time_s, double yaw, double sigma, double field_ratio) noexcept {
  Measurement m;
  m.kind = MeasurementKind::kCompass;
  m.time_s = time_s;
  m.values = {yaw, field_ratio, 0.0, 0.0, 0.0, 0.0};
  m.covariance(0, 0) = sigma * sigma;
  add(m);
}

void RobotStateEkf::addSlamPose(double time_s, double x, double y, double yaw,
                                const Eigen::Matrix3d& covariance) noexcept {
  Measurement m;
  m.kind = MeasurementKind::kSlamPose;
  m.time_s = time_s;
  m.values = {x, y, yaw, 0.0, 0.0, 0.0};
  m.covariance = covariance;
  add(m);
}

}  // namespace usard::state
