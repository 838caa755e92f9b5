// Simulated frames as the capture stage would emit them (RgbdFrame with ground truth).
#pragma once

#include <rgbdflow/capture/sim/simulator.hpp>
#include <rgbdflow/messages.hpp>

#include <memory>

namespace rgbdflow::testing {

inline std::shared_ptr<GroundTruth> truth_message(const capture::sim::GroundTruth& g) {
  auto t = std::make_shared<GroundTruth>();
  t->valid = true;
  t->position = g.position;
  t->velocity = g.velocity;
  t->orientation = g.orientation;
  t->yaw = g.yaw;
  t->markers = g.markers;
  return t;
}

// Camera c's frame of a rendered tick (images cloned: the simulator reuses its buffers).
inline std::shared_ptr<RgbdFrame> frame_message(const capture::sim::SimFrame& f,
                                                std::shared_ptr<const GroundTruth> truth = nullptr) {
  auto m = std::make_shared<RgbdFrame>();
  m->tick = f.tick;
  m->stamp = f.stamp;
  m->delivered = f.delivered;
  m->depth = f.raw_disparity.clone();
  m->bgr = f.bgr.clone();
  m->truth = std::move(truth);
  return m;
}

}  // namespace rgbdflow::testing
