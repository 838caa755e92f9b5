// rgbdflow/ports.hpp: typed port handles, the way a stage names its ports in code.
//
// A stage declares each port once, as a member handle bound in its declare() (stage_spec.hpp):
//     Input<PoseMeasurement> pose_;            spec.input(pose_, "pose", "...")
//     Output<TrackEstimate> estimate_;         spec.output(estimate_, "estimate", "...")
// and reads and writes it through the handle in process():
//     auto pose = io.get(pose_);               // std::shared_ptr<const PoseMeasurement>
//     io.emit(estimate_, std::move(e));        // e must be a std::shared_ptr<TrackEstimate>
// The message type is part of the handle, so reading or emitting the wrong type does not compile;
// the port's position is assigned by the declaration, never written by hand. A handle that was
// not declared throws std::logic_error when used.
#pragma once

#include <cstddef>
#include <limits>

namespace rgbdflow {

class StageIO;
struct StageContext;
template <typename Options>
class StageSpec;

namespace port_detail {
inline constexpr std::size_t kUnbound = std::numeric_limits<std::size_t>::max();

// Position of the port in the stage's inputs or outputs, set by StageSpec when declared.
class Handle {
 public:
  bool bound() const { return index_ != kUnbound; }

 protected:
  std::size_t index_ = kUnbound;
  friend class ::rgbdflow::StageIO;
  friend struct ::rgbdflow::StageContext;
  template <typename Options>
  friend class ::rgbdflow::StageSpec;
};

template <typename T>
class Typed : public Handle {
 public:
  using Type = T;  // the message type on the port
};
}  // namespace port_detail

// One message of type T per tick (declared with input() or optional_input(); an unconnected
// optional input reads as null).
template <typename T>
class Input : public port_detail::Typed<T> {};

// One message of type T per camera of the rig per tick; unconnected cameras read as null.
template <typename T>
class PerCameraInput : public port_detail::Typed<T> {};

// A message of any type (generic sinks such as writers); read as the base Message.
class AnyInput : public port_detail::Handle {};

// Exactly one message of type T per tick.
template <typename T>
class Output : public port_detail::Typed<T> {};

// Exactly one message of type T per camera of the rig per tick.
template <typename T>
class PerCameraOutput : public port_detail::Typed<T> {};

}  // namespace rgbdflow
