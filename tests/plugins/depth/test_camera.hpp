// test_camera.hpp: the Kinect the depth tests run on (depth_pipeline_test, demand_driven_test): a
// small rotation between its cameras about a skew axis and a 3rd-degree depth correction.
#pragma once

#include <rgbdflow/rig.hpp>

namespace rgbdflow::depth::test {

inline CameraSpec kinect_camera() {
  CameraSpec c;
  c.id = "k0";
  c.ir = {640, 480, 594.21, 591.04, 339.31, 242.74};
  c.rgb = {640, 480, 529.22, 525.56, 328.94, 267.48};
  c.ir_to_rgb.R = Eigen::AngleAxisd(0.01, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  c.ir_to_rgb.T = {0.020, -0.001, -0.011};
  c.correction.coefficients = {0.04, 0.05, 0.01, -0.003};
  return c;
}

}  // namespace rgbdflow::depth::test
