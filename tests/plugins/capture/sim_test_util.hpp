// Shared helpers of the simulator tests.
#pragma once

#include <rgbdflow/capture/sim/scene.hpp>
#include <rgbdflow/rig.hpp>

namespace rgbdflow::capture::sim::test {

// A camera with the typical Kinect intrinsics at `eye` looking at `target`, no bias, no
// interference, identity ir_to_rgb.
inline CameraSpec make_camera(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  CameraSpec c;
  c.id = "t";
  c.ir = Intrinsics{640, 480, 594.21, 591.04, 339.31, 242.74};
  c.rgb = Intrinsics{640, 480, 529.22, 525.56, 328.94, 267.48};
  c.sim.true_camera_to_world = look_at(eye, target);
  c.camera_to_world = c.sim.true_camera_to_world;
  c.sim.depth_bias = {0.0};
  c.sim.interference_rate = 0.0;
  return c;
}

}  // namespace rgbdflow::capture::sim::test
