// The motion models (constant velocity, paper eqs. 16-21; constant acceleration); contracts in
// motion_model.hpp.
#include <rgbdflow/filters/motion_model.hpp>

#include <stdexcept>

namespace rgbdflow::filters {

int motion_state_size(MotionModelKind kind) { return kind == MotionModelKind::kConstantAcceleration ? 9 : 6; }

MotionModel make_constant_velocity_model(double dt, double accel_psd, double measurement_sigma) {
  if (!(dt > 0)) throw std::invalid_argument("constant-velocity model: dt must be > 0");
  if (!(accel_psd >= 0)) {
    throw std::invalid_argument("constant-velocity model: accel_psd must be >= 0");
  }
  if (!(measurement_sigma > 0)) {
    throw std::invalid_argument("constant-velocity model: measurement_sigma must be > 0");
  }
  const Eigen::Matrix3d I3 = Eigen::Matrix3d::Identity();
  MotionModel m;
  m.kind = MotionModelKind::kConstantVelocity;
  m.F = Eigen::MatrixXd::Identity(6, 6);
  m.F.block<3, 3>(0, 3) = dt * I3;
  m.Finv = Eigen::MatrixXd::Identity(6, 6);
  m.Finv.block<3, 3>(0, 3) = -dt * I3;
  m.H = Eigen::MatrixXd::Zero(3, 6);
  m.H.block<3, 3>(0, 0) = I3;
  m.Q = Eigen::MatrixXd::Zero(6, 6);
  m.Q.block<3, 3>(0, 0) = accel_psd * dt * dt * dt / 3.0 * I3;
  m.Q.block<3, 3>(0, 3) = accel_psd * dt * dt / 2.0 * I3;
  m.Q.block<3, 3>(3, 0) = accel_psd * dt * dt / 2.0 * I3;
  m.Q.block<3, 3>(3, 3) = accel_psd * dt * I3;
  m.R = measurement_sigma * measurement_sigma * Eigen::MatrixXd::Identity(3, 3);
  return m;
}

MotionModel make_constant_acceleration_model(double dt, double jerk_psd, double measurement_sigma) {
  if (!(dt > 0)) throw std::invalid_argument("constant-acceleration model: dt must be > 0");
  if (!(jerk_psd >= 0)) throw std::invalid_argument("constant-acceleration model: jerk_psd must be >= 0");
  if (!(measurement_sigma > 0)) {
    throw std::invalid_argument("constant-acceleration model: measurement_sigma must be > 0");
  }
  const Eigen::Matrix3d I3 = Eigen::Matrix3d::Identity();
  // Per axis, with powers d_k = dt^k / k!:  F = [[1, d1, d2], [0, 1, d1], [0, 0, 1]].
  const double d1 = dt, d2 = dt * dt / 2.0;
  MotionModel m;
  m.kind = MotionModelKind::kConstantAcceleration;
  m.F = Eigen::MatrixXd::Identity(9, 9);
  m.F.block<3, 3>(0, 3) = d1 * I3;
  m.F.block<3, 3>(0, 6) = d2 * I3;
  m.F.block<3, 3>(3, 6) = d1 * I3;
  m.Finv = Eigen::MatrixXd::Identity(9, 9);  // F(-dt)
  m.Finv.block<3, 3>(0, 3) = -d1 * I3;
  m.Finv.block<3, 3>(0, 6) = d2 * I3;
  m.Finv.block<3, 3>(3, 6) = -d1 * I3;
  m.H = Eigen::MatrixXd::Zero(3, 9);
  m.H.block<3, 3>(0, 0) = I3;
  const double dt2 = dt * dt, dt3 = dt2 * dt, dt4 = dt3 * dt, dt5 = dt4 * dt;
  const double q[3][3] = {
      {dt5 / 20.0, dt4 / 8.0, dt3 / 6.0}, {dt4 / 8.0, dt3 / 3.0, dt2 / 2.0}, {dt3 / 6.0, dt2 / 2.0, dt}};
  m.Q = Eigen::MatrixXd::Zero(9, 9);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m.Q.block<3, 3>(3 * i, 3 * j) = jerk_psd * q[i][j] * I3;
  }
  m.R = measurement_sigma * measurement_sigma * Eigen::MatrixXd::Identity(3, 3);
  return m;
}

MotionModel make_motion_model(MotionModelKind kind, double dt, double psd, double measurement_sigma) {
  if (kind == MotionModelKind::kImm) {
    throw std::invalid_argument("motion model: the IMM is two constant-velocity modes, not one model");
  }
  return kind == MotionModelKind::kConstantAcceleration ? make_constant_acceleration_model(dt, psd, measurement_sigma)
                                                        : make_constant_velocity_model(dt, psd, measurement_sigma);
}

RobustHinfParams make_robust_hinf_params(const MotionModel& model, const RobustHinfTuning& t,
                                         const Eigen::VectorXd& x0) {
  const Eigen::Index n = model.F.rows();
  const Eigen::MatrixXd In = Eigen::MatrixXd::Identity(n, n);
  RobustHinfParams p;
  p.F = model.F;
  p.H = model.H;
  p.Q = model.Q;
  p.R = model.R;
  p.M1 = t.m1 * In;
  p.M2 = t.m2 * model.H;
  p.N = t.n * In;
  p.L = t.l * model.H;  // position only
  p.theta = t.theta;
  p.theta_fraction = t.theta_fraction;
  p.alpha = t.alpha;
  p.eps = t.eps;
  p.S1 = t.s1 * In;
  p.S2 = t.s2 * In;
  p.x0 = x0.size() == 0 ? Eigen::VectorXd::Zero(n) : x0;
  p.pt_bound_fraction = t.pt_bound_fraction;
  return p;
}

KalmanParams make_kalman_params(const MotionModel& model, double p0, const Eigen::VectorXd& x0) {
  const Eigen::Index n = model.F.rows();
  KalmanParams p;
  p.F = model.F;
  p.H = model.H;
  p.Q = model.Q;
  p.R = model.R;
  p.P0 = p0 * Eigen::MatrixXd::Identity(n, n);
  p.x0 = x0.size() == 0 ? Eigen::VectorXd::Zero(n) : x0;
  return p;
}

}  // namespace rgbdflow::filters
