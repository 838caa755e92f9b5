// Conversions between rgbdflow messages and the ROS 2 / rgbdflow_msgs IDL structs, against
// hand-computed values (rgbdflow/dds/convert.hpp states the conventions).
#include <rgbdflow/dds/convert.hpp>
#include <rgbdflow/dds/domain.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

namespace rgbdflow::dds {
namespace {

TEST(DdsConvert, StampToRosTime) {
  RosTime t = to_ros_time(12.25);
  EXPECT_EQ(t.sec, 12);
  EXPECT_EQ(t.nanosec, 250000000u);
  t = to_ros_time(1.0 / 30.0);  // tick 1 at 30 Hz
  EXPECT_EQ(t.sec, 0);
  EXPECT_EQ(t.nanosec, 33333333u);
  t = to_ros_time(2.9999999999);  // rounds to the next second: carried, never nanosec = 1e9
  EXPECT_EQ(t.sec, 3);
  EXPECT_EQ(t.nanosec, 0u);
  t = to_ros_time(-0.25);  // ROS: sec negative, 0 <= nanosec < 1e9
  EXPECT_EQ(t.sec, -1);
  EXPECT_EQ(t.nanosec, 750000000u);
  EXPECT_DOUBLE_EQ(from_ros_time(to_ros_time(12.25)), 12.25);
  EXPECT_NEAR(from_ros_time(to_ros_time(123.456789012)), 123.456789012, 1e-9);
}

TEST(DdsConvert, QuaternionIsXyzw) {
  const Eigen::Quaterniond q(0.5, 0.1, 0.2, 0.3);  // Eigen's constructor: w x y z
  const RosQuaternion r = to_ros(q);
  EXPECT_EQ(r.x, 0.1);
  EXPECT_EQ(r.y, 0.2);
  EXPECT_EQ(r.z, 0.3);
  EXPECT_EQ(r.w, 0.5);
  const Eigen::Quaterniond back = from_ros(r);
  EXPECT_EQ(back.w(), 0.5);
  EXPECT_EQ(back.x(), 0.1);
}

TEST(DdsConvert, PoseCovarianceLayout) {
  FusedEstimate f;
  f.valid = true;
  f.stamp = 4.5;
  f.position = {1.0, -2.0, 0.25};
  f.P << 11, 12, 13,  //
      21, 22, 23,     //
      31, 32, 33;
  // 90 degrees about z: (x y z w) = (0, 0, sin 45, cos 45).
  f.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  const std::string frame = "world";
  const RosPoseWithCovarianceStamped m = to_pose(f, frame, 1e6);
  EXPECT_EQ(m.header.stamp.sec, 4);
  EXPECT_EQ(m.header.stamp.nanosec, 500000000u);
  EXPECT_STREQ(m.header.frame_id, "world");
  EXPECT_EQ(m.pose.pose.position.x, 1.0);
  EXPECT_EQ(m.pose.pose.position.y, -2.0);
  EXPECT_EQ(m.pose.pose.position.z, 0.25);
  EXPECT_NEAR(m.pose.pose.orientation.x, 0.0, 1e-15);
  EXPECT_NEAR(m.pose.pose.orientation.z, std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(m.pose.pose.orientation.w, std::sqrt(0.5), 1e-15);
  // Row-major 6x6: the position block is P, cross terms 0, the orientation diagonal 1e6.
  const double expected[36] = {11, 12, 13, 0,   0, 0, 21, 22, 23, 0, 0,   0, 31, 32, 33, 0, 0, 0,
                               0,  0,  0,  1e6, 0, 0, 0,  0,  0,  0, 1e6, 0, 0,  0,  0,  0, 0, 1e6};
  for (int i = 0; i < 36; ++i) EXPECT_EQ(m.pose.covariance[i], expected[i]) << "element " << i;
}

TEST(DdsConvert, CameraEstimateRoundTrip) {
  TrackEstimate e;
  e.tick = 41;
  e.stamp = 41.0 / 30.0;
  e.valid = true;
  e.measured = true;
  e.x << 1, 2, 3, 0.1, 0.2, 0.3;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) e.P(r, c) = 10 * r + c + 0.5;
  e.measurement = {1.01, 2.02, 3.03};
  e.rotation = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  e.distance = 3.7416;
  e.K << 1e-4, 2e-5, 3e-5, 2e-5, 4e-4, 5e-5, 3e-5, 5e-5, 9e-4;
  e.measurement_share = 0.625;
  auto truth = std::make_shared<GroundTruth>();
  truth->valid = true;
  truth->position = {0.5, 0.6, 0.12};
  truth->velocity = {0.3, -0.1, 0};
  truth->orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()));
  truth->yaw = 0.7;
  truth->visible_mask = 0b10110;
  e.truth = truth;

  const std::string id = "k3";
  const CameraEstimateMsg m = to_camera_estimate(e, id, 3);
  EXPECT_STREQ(m.header.frame_id, "k3");
  EXPECT_STREQ(m.camera_id, "k3");
  EXPECT_EQ(m.camera_index, 3);
  EXPECT_EQ(m.tick, 41u);
  EXPECT_EQ(m.header.stamp.sec, 1);
  EXPECT_EQ(m.header.stamp.nanosec, 366666667u);  // 41/30 = 1.3666666667 s
  EXPECT_EQ(m.covariance[1], 1.5);                // P(0, 1): row-major
  EXPECT_EQ(m.covariance[6], 10.5);               // P(1, 0)
  EXPECT_EQ(m.k[1], 2e-5);
  EXPECT_EQ(m.k[5], 5e-5);  // K(1, 2)
  EXPECT_EQ(m.measurement_share, 0.625);
  EXPECT_EQ(m.rotation[1], e.rotation(0, 1));
  EXPECT_EQ(m.truth_orientation.w, truth->orientation.w());
  EXPECT_EQ(m.truth_visible_mask, 0b10110u);

  const ReceivedEstimate r = from_camera_estimate(m);
  EXPECT_EQ(r.camera_id, "k3");
  EXPECT_EQ(r.camera_index, 3);
  EXPECT_EQ(r.tick, 41u);
  EXPECT_NEAR(r.stamp, e.stamp, 1e-9);
  ASSERT_TRUE(r.estimate);
  EXPECT_TRUE(r.estimate->valid);
  EXPECT_TRUE(r.estimate->measured);
  EXPECT_EQ(r.estimate->x, e.x);
  EXPECT_EQ(r.estimate->P, e.P);
  EXPECT_EQ(r.estimate->K, e.K);
  EXPECT_EQ(r.estimate->rotation, e.rotation);
  EXPECT_EQ(r.estimate->measurement, e.measurement);
  EXPECT_EQ(r.estimate->distance, e.distance);
  EXPECT_EQ(r.estimate->measurement_share, 0.625);
  ASSERT_TRUE(r.estimate->truth);
  EXPECT_EQ(r.estimate->truth->position, truth->position);
  EXPECT_EQ(r.estimate->truth->velocity, truth->velocity);
  EXPECT_EQ(r.estimate->truth->orientation.coeffs(), truth->orientation.coeffs());
  EXPECT_EQ(r.estimate->truth->yaw, 0.7);
  EXPECT_EQ(r.estimate->truth->visible_mask, 0b10110u);
}

TEST(DdsConvert, EstimateWithoutTruth) {
  TrackEstimate e;  // valid = false
  const std::string id = "k0";
  const CameraEstimateMsg m = to_camera_estimate(e, id, 0);
  EXPECT_FALSE(m.valid);
  EXPECT_FALSE(m.has_truth);
  const ReceivedEstimate r = from_camera_estimate(m);
  EXPECT_FALSE(r.estimate->valid);
  EXPECT_FALSE(r.estimate->truth);
}

TEST(DdsConvert, RigTransforms) {
  Rig rig;
  CameraSpec c;
  c.id = "k1";
  c.camera_to_world.R = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  c.camera_to_world.T = {1, 2, 2.5};
  rig.cameras.push_back(c);
  const std::string world = "world";
  const auto ts = to_transforms(rig, world, 0.0);
  ASSERT_EQ(ts.size(), 1u);
  EXPECT_STREQ(ts[0].header.frame_id, "world");
  EXPECT_STREQ(ts[0].child_frame_id, "k1");
  EXPECT_EQ(ts[0].transform.translation.x, 1.0);
  EXPECT_EQ(ts[0].transform.translation.z, 2.5);
  // 180 degrees about x: (x y z w) = (1, 0, 0, 0) up to sign.
  EXPECT_NEAR(std::abs(ts[0].transform.rotation.x), 1.0, 1e-12);
  EXPECT_NEAR(ts[0].transform.rotation.w, 0.0, 1e-12);
  EXPECT_EQ(ts[0].header.stamp.sec, 0);
}

TEST(DdsConvert, DefaultConfigXml) {
  TransportOptions o;
  std::string x = default_config_xml(o);
  EXPECT_NE(x.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
  EXPECT_NE(x.find("<ParticipantIndex>auto</ParticipantIndex>"), std::string::npos);
  EXPECT_NE(x.find("<Peer address=\"127.0.0.1\"/>"), std::string::npos);
  EXPECT_NE(x.find("<NetworkInterface address=\"127.0.0.1\"/>"), std::string::npos);
  o.peers = {"10.0.0.2", "127.0.0.1"};  // a remote peer: Cyclone picks the interface
  x = default_config_xml(o);
  EXPECT_EQ(x.find("NetworkInterface"), std::string::npos);
  EXPECT_NE(x.find("<Peer address=\"10.0.0.2\"/>"), std::string::npos);
  EXPECT_TRUE(is_loopback_address("127.0.0.1:7410"));
  EXPECT_TRUE(is_loopback_address("localhost"));
  EXPECT_FALSE(is_loopback_address("10.0.0.2"));
}

// A plausible estimate as it comes off the wire: camera 1, P = diag(1..6) 1e-4 with one
// correlation (0.5e-4 between x and y: still positive definite), identity rotation.
CameraEstimateMsg plausible() {
  CameraEstimateMsg m{};
  m.header.stamp.sec = 3;
  m.header.stamp.nanosec = 500000000;
  m.camera_index = 1;
  m.valid = true;
  for (int i = 0; i < 6; ++i) m.x[i] = 0.25 * i;
  for (int i = 0; i < 6; ++i) m.covariance[i * 6 + i] = 1e-4 * (i + 1);
  m.covariance[1] = m.covariance[6] = 0.5e-4;
  m.rotation[0] = m.rotation[4] = m.rotation[8] = 1.0;
  m.k[0] = m.k[4] = m.k[8] = 1e-5;
  m.distance = 2.0;
  m.truth_orientation.w = 1.0;
  return m;
}

TEST(DdsEstimateProblem, PlausibleEstimateIsAccepted) { EXPECT_EQ(estimate_problem(plausible(), 1), ""); }

TEST(DdsEstimateProblem, NonFiniteStateOrCovarianceIsRejected) {
  CameraEstimateMsg m = plausible();
  m.x[3] = std::nan("");
  EXPECT_EQ(estimate_problem(m, 1), "non-finite state");
  m = plausible();
  m.covariance[35] = INFINITY;
  EXPECT_EQ(estimate_problem(m, 1), "non-finite covariance");
  m = plausible();
  m.distance = std::nan("");
  EXPECT_EQ(estimate_problem(m, 1), "non-finite K, measurement, rotation or distance");
  m = plausible();
  m.has_truth = true;
  m.truth_position.y = std::nan("");
  EXPECT_EQ(estimate_problem(m, 1), "non-finite ground truth");
}

TEST(DdsEstimateProblem, MeasurementShareMustLieInZeroToOne) {
  CameraEstimateMsg m = plausible();
  for (const double ok : {0.0, 0.4, 1.0}) {
    m.measurement_share = ok;
    EXPECT_EQ(estimate_problem(m, 1), "") << ok;
  }
  m.measurement_share = 1.5;
  EXPECT_EQ(estimate_problem(m, 1), "measurement_share 1.5 is not in [0, 1]");
  m.measurement_share = -0.25;
  EXPECT_EQ(estimate_problem(m, 1), "measurement_share -0.25 is not in [0, 1]");
  m.measurement_share = std::nan("");
  EXPECT_EQ(estimate_problem(m, 1), "measurement_share nan is not in [0, 1]");
}

TEST(DdsEstimateProblem, InvalidEstimatesNumbersAreNotChecked) {
  CameraEstimateMsg m = plausible();
  m.valid = false;  // a camera that lost the robot: the fusion does not use it
  m.x[0] = std::nan("");
  EXPECT_EQ(estimate_problem(m, 1), "");
}

TEST(DdsEstimateProblem, CovarianceMustBeSymmetricAndPositiveSemiDefinite) {
  CameraEstimateMsg m = plausible();
  m.covariance[6] = 0.4e-4;  // P(1,0) != P(0,1) = 0.5e-4
  EXPECT_EQ(estimate_problem(m, 1), "covariance is not symmetric");
  m = plausible();
  m.covariance[1] = m.covariance[6] = 2e-4;  // x/y block [[1 2][2 2]] 1e-4: eigenvalue (3 - sqrt 17)/2 1e-4 < 0
  EXPECT_EQ(estimate_problem(m, 1), "covariance is not positive semi-definite");
  m = plausible();
  m.covariance[35] = -1e-4;  // a negative variance
  EXPECT_EQ(estimate_problem(m, 1), "covariance is not positive semi-definite");
  m = plausible();
  m.covariance[1] = m.covariance[6] = std::sqrt(2.0) * 1e-4;  // [[1 r][r 2]] 1e-4, r^2 = 2: singular, PSD
  EXPECT_EQ(estimate_problem(m, 1), "");
}

TEST(DdsEstimateProblem, CameraIndexAndStampMustBeTheRigsAndValid) {
  EXPECT_EQ(estimate_problem(plausible(), 0), "camera_index 1 is not the rig's index 0 of this camera");
  CameraEstimateMsg m = plausible();
  m.header.stamp.nanosec = 1000000000;
  EXPECT_EQ(estimate_problem(m, 1), "stamp nanosec 1000000000 is not below 1e9");
  m = plausible();
  m.header.stamp.sec = 0;  // stamp 0 is the simulator's first tick: not rejected by value
  m.header.stamp.nanosec = 0;
  EXPECT_EQ(estimate_problem(m, 1), "");
}

}  // namespace
}  // namespace rgbdflow::dds
