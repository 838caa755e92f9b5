#include <rgbdflow/capture/sim/scene.hpp>

namespace rgbdflow::capture::sim {

RigidTransform look_at(Eigen::Vector3d eye, Eigen::Vector3d target, Eigen::Vector3d up) {
  const Eigen::Vector3d forward = (target - eye).normalized();
  const Eigen::Vector3d right = forward.cross(up).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  RigidTransform t;
  t.R.col(0) = right;
  t.R.col(1) = down;
  t.R.col(2) = forward;
  t.T = eye;
  return t;
}

std::vector<Obstacle> SceneConfig::default_obstacles() {
  return {
      // Cabinet against the east wall, below camera k1.
      Obstacle{{3.6, 0.9, 0.0}, {3.95, 1.7, 1.7}, {70, 95, 125}},
      // Shelf in the north-west corner, below camera k2.
      Obstacle{{0.05, 3.2, 0.0}, {0.8, 3.95, 1.7}, {120, 80, 50}},
  };
}

std::array<Eigen::Vector3d, 3> RobotGeometry::marker_points() const {
  std::array<Eigen::Vector3d, 3> p;
  for (int i = 0; i < 3; ++i)
    p[i] = Eigen::Vector3d(markers.centres[i].x(), markers.centres[i].y(), height + markers.thickness);
  return p;
}

Eigen::Vector3d RobotGeometry::marker_centroid() const {
  const auto p = marker_points();
  return (p[0] + p[1] + p[2]) / 3.0;
}

}  // namespace rgbdflow::capture::sim
