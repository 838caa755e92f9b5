// rgbdflow/message.hpp: the base of every message that travels along a graph edge.
//
// A message is immutable once sent: stages emit std::shared_ptr<const T>, so fan-out never copies
// images. Every message carries the tick (dense sequence number of the frame set, from 0), the
// timestamp of the frame set (seconds) and the camera index it belongs to (-1 for none).
// Each concrete type names itself with a static kTypeName used for port types; edges between
// ports of different types are rejected when a graph is loaded, so the executor can hand a stage
// its inputs without dynamic casts.
#pragma once

#include <rgbdflow/export.hpp>
#include <rgbdflow/serialize.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

namespace rgbdflow {

struct RGBDFLOW_API Message {
  std::uint64_t tick = 0;
  double stamp = 0.0;
  int camera = -1;

  Message() = default;
  Message(const Message&) = default;
  Message& operator=(const Message&) = default;
  virtual ~Message();
  virtual std::string_view type_name() const = 0;
  // Appends the payload (not the header fields) to the archive.
  virtual void write_payload(BinaryWriter& w) const = 0;
  // The message's scalar fields as a flat JSON object (numbers and booleans; images are left
  // out), for CSV sinks and logs. Keys are stable column names, e.g. "x", "p_xx", "weight_k0".
  virtual nlohmann::json fields() const;
};

// Port type that accepts any message type (generic sinks such as io.csv).
inline constexpr const char* kAnyType = "*";

using MessagePtr = std::shared_ptr<const Message>;

// Serialises a message with its type name and header, so read_message() can rebuild it.
RGBDFLOW_API void write_message(const Message& m, BinaryWriter& w);
// Rebuilds a message written by write_message(); throws std::runtime_error on unknown types or
// truncated data.
RGBDFLOW_API MessagePtr read_message(BinaryReader& r);

// Registers a payload reader for a message type (core types register themselves; plugins that
// define their own message types call this from a static initialiser).
using PayloadReader = std::function<std::shared_ptr<Message>(BinaryReader&)>;
RGBDFLOW_API void register_message_type(std::string type_name, PayloadReader reader);

// CRTP helper giving a message type its type name: struct Foo : MessageOf<Foo> { static constexpr
// const char* kTypeName = "Foo"; ... void write_payload(...) const override; static
// std::shared_ptr<Message> read_payload(BinaryReader&); }.
template <typename Derived>
struct MessageOf : Message {
  std::string_view type_name() const override { return Derived::kTypeName; }
};

}  // namespace rgbdflow
