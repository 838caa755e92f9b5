// rgbdflow/capture/sim/scene.hpp: geometry of the simulated lab (docs/architecture.md "Simulator").
//
// World (room) frame: x, y on the floor in [0, size.x] x [0, size.y] m, z up in [0, size.z] m.
// Camera frames are OpenCV's (x right, y down, z forward). Colours are BGR in 8-bit levels
// (0..255) before shading; shading multiplies them by a light level in [0, 1].
#pragma once

#include <rgbdflow/camera_model.hpp>

#include <Eigen/Core>

#include <array>
#include <vector>

namespace rgbdflow::capture::sim {

// camera_to_world of a camera at `eye` looking at `target` with OpenCV axes: the columns of R
// are right = normalize(forward x up), down = forward x right, forward = normalize(target - eye);
// T = eye. Precondition: target != eye and forward not parallel to up.
RigidTransform look_at(Eigen::Vector3d eye, Eigen::Vector3d target, Eigen::Vector3d up = Eigen::Vector3d(0, 0, 1));

// Axis-aligned box in the world frame that occludes (depth and colour).
struct Obstacle {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();  // m
  Eigen::Vector3d max = Eigen::Vector3d::Zero();  // m
  Eigen::Vector3d bgr{90, 110, 140};              // albedo, 8-bit levels
};

struct SceneConfig {
  Eigen::Vector3d room_size{4.0, 4.0, 3.0};  // m; floor at z = 0, ceiling at z = size.z
  std::vector<Obstacle> obstacles = default_obstacles();
  Eigen::Vector3d light_position{2.0, 2.0, 2.95};  // ceiling light, m
  double ambient = 0.35;                           // light level from ambient light when the room light is on
  double diffuse = 0.65;  // Lambertian gain of the ceiling light: level = ambient + diffuse cos

  // Two tall boxes: a cabinet against the east wall and a shelf in the north-west corner,
  // each below a camera of the default lab. Clear of the default robot path (with the body);
  // each hides the robot from the camera above it when the robot comes near, never from all
  // cameras (checked by the tests).
  static std::vector<Obstacle> default_obstacles();
  // Objects of the markers' yellow in a room of this size (RealismConfig::distractors): a bin in
  // the south-east corner, a poster on the west wall, a strip of floor tape along the south wall
  // and a marker-sized square of tape on the floor beside the default path; each seen by
  // several cameras of the default lab, none on the robot's default paths.
  static std::vector<Obstacle> distractors(const Eigen::Vector3d& room_size);
};

// Flat marker discs lying on the robot's top plate. Robot frame: x forward (heading), y left,
// z up, origin at the centre of the body's footprint.
struct MarkerGeometry {
  // Disc centres (x, y) in the robot frame, m. Index 0 is the front (apex) marker, the one
  // farthest from the other two; 1 = back left, 2 = back right.
  std::array<Eigen::Vector2d, 3> centres{Eigen::Vector2d(0.15, 0.0), Eigen::Vector2d(-0.12, 0.12),
                                         Eigen::Vector2d(-0.12, -0.12)};
  double radius = 0.04;               // m
  double thickness = 0.002;           // m; the visible disc surface is this far above the top plate
  Eigen::Vector3d bgr{30, 210, 235};  // yellow (OpenCV hue about 26)
};

// Pioneer-like robot: a box length x width x height (length along the heading).
struct RobotGeometry {
  double length = 0.45;                   // m, along the robot x axis
  double width = 0.38;                    // m
  double height = 0.24;                   // m; top plate at z = height above the body's base
  Eigen::Vector3d side_bgr{35, 35, 140};  // dark red body sides
  Eigen::Vector3d top_bgr{60, 60, 60};    // dark grey top plate
  MarkerGeometry markers;

  // Marker disc centres (on their visible surface) in the robot frame, m.
  std::array<Eigen::Vector3d, 3> marker_points() const;
  // Mean of the three marker points: the point the ground truth calls the robot position.
  Eigen::Vector3d marker_centroid() const;
};

}  // namespace rgbdflow::capture::sim
