#include <rgbdflow/capture/sim/motion.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace rgbdflow::capture::sim {
namespace {

class MotionTest : public ::testing::TestWithParam<MotionKind> {};

TEST_P(MotionTest, GroundTruthIsConsistentAndBounded) {
  MotionConfig m;
  m.kind = GetParam();
  const RobotGeometry robot;
  const Trajectory traj(m, robot, 42);
  const double dt = 1.0 / 30.0;
  double max_acc = 0.0;
  Eigen::Vector3d prev_v = traj.at(0).velocity;
  for (int k = 1; k < 30 * 120; ++k) {
    const double t = k * dt;
    const GroundTruth g = traj.at(t);
    const Eigen::Vector2d r = g.position.head<2>() - m.centre;
    if (m.kind != MotionKind::figure_eight) {
      EXPECT_GE(r.norm(), m.radius_min - 1e-6);
      EXPECT_LE(r.norm(), m.radius_max + 1e-6);
    }
    EXPECT_GT(g.position.x(), 0.3);
    EXPECT_LT(g.position.x(), 3.7);
    EXPECT_GT(g.position.y(), 0.3);
    EXPECT_LT(g.position.y(), 3.7);
    const double v = g.velocity.head<2>().norm();
    EXPECT_GE(v, m.speed_min - 1e-9);
    EXPECT_LE(v, m.speed_max + 1e-9);
    // Heading along the velocity.
    EXPECT_NEAR(std::remainder(g.yaw - std::atan2(g.velocity.y(), g.velocity.x()), 2 * M_PI), 0.0, 1e-9);
    // Velocity agrees with a central difference of the positions (a second formulation).
    const Eigen::Vector3d fd = (traj.at(t + 1e-4).position - traj.at(t - 1e-4).position) / 2e-4;
    EXPECT_LT((fd - g.velocity).norm(), 2e-3) << "t=" << t;
    // Position is the marker centroid; the front marker is the triangle's apex.
    EXPECT_LT(((g.markers[0] + g.markers[1] + g.markers[2]) / 3.0 - g.position).norm(), 1e-12);
    const Eigen::Vector3d fwd(std::cos(g.yaw), std::sin(g.yaw), 0);
    EXPECT_GT((g.markers[0] - g.position).dot(fwd), 0.15);
    if (m.kind == MotionKind::flying) {
      EXPECT_GE(g.position.z(), m.z_min - 1e-9);
      EXPECT_LE(g.position.z(), m.z_max + 1e-9);
    } else {
      EXPECT_NEAR(g.position.z(), 0.242, 1e-12);
    }
    max_acc = std::max(max_acc, (g.velocity - prev_v).norm() / dt);
    prev_v = g.velocity;
  }
  // Tangential bound pi (0.6 - 0.2) / 10 = 0.126 m/s^2 plus centripetal v^2 kappa (<= 0.36 / 0.6).
  EXPECT_LT(max_acc, 1.0);
  EXPECT_GT(max_acc, 0.05);
}

INSTANTIATE_TEST_SUITE_P(Kinds, MotionTest,
                         ::testing::Values(MotionKind::subcircular, MotionKind::figure_eight, MotionKind::flying));

TEST(Motion, SpeedCoversTheRangeAndSeedChangesThePath) {
  const MotionConfig m;
  const Trajectory a(m, RobotGeometry{}, 1), b(m, RobotGeometry{}, 1), c(m, RobotGeometry{}, 2);
  double vmin = 1e9, vmax = 0;
  for (int k = 0; k < 600; ++k) {
    vmin = std::min(vmin, a.speed(k * 0.05));
    vmax = std::max(vmax, a.speed(k * 0.05));
  }
  EXPECT_NEAR(vmin, 0.2, 0.01);
  EXPECT_NEAR(vmax, 0.6, 0.01);
  EXPECT_EQ(a.at(12.3).position, b.at(12.3).position);
  EXPECT_GT((a.at(12.3).position - c.at(12.3).position).norm(), 1e-3);
  // Orientation quaternion is a rotation about z by yaw.
  const GroundTruth g = a.at(3.0);
  EXPECT_NEAR(g.orientation.w(), std::cos(g.yaw / 2), 1e-12);
  EXPECT_NEAR(g.orientation.z(), std::sin(g.yaw / 2), 1e-12);
}

}  // namespace
}  // namespace rgbdflow::capture::sim
