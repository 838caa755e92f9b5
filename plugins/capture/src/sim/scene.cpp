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

std::vector<Obstacle> SceneConfig::distractors(const Eigen::Vector3d& room) {
  const double X = room.x(), Y = room.y();
  return {
      // A yellow bin in the south-east corner.
      Obstacle{{X - 0.55, 0.2, 0.0}, {X - 0.2, 0.55, 0.45}, {20, 190, 225}},
      // A yellow poster on the west wall.
      Obstacle{{0.0, 0.4 * Y, 1.0}, {0.005, 0.6 * Y, 1.7}, {60, 200, 230}},
      // A strip of yellow floor tape along the south wall.
      Obstacle{{0.35 * X, 0.15, 0.0}, {0.65 * X, 0.2, 0.002}, {30, 200, 230}},
      // A marker-sized square of the same tape inside the default loop, a few cm from the body of
      // a robot on the subcircular path's north side.
      Obstacle{{0.575 * X, 0.725 * Y, 0.0}, {0.575 * X + 0.07, 0.725 * Y + 0.07, 0.002}, {30, 200, 230}},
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
