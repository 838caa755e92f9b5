// rgbdflow/view/foxglove_server.hpp: an HTTP + WebSocket server (Boost.Beast) on one thread of its
// own that serves a few static files and speaks the Foxglove WebSocket protocol v1 (subprotocol
// foxglove.websocket.v1; docs/live-view.md).
//
// Protocol (the specification in the foxglove/ws-protocol repository):
//   - a WebSocket upgrade must offer the subprotocol foxglove.websocket.v1 (else HTTP 400);
//   - on connection the server sends serverInfo (capabilities "parameters") and one advertise
//     with every channel (JSON encoding, JSON Schema schemas);
//   - the client sends subscribe / unsubscribe, getParameters / setParameters (the parameter
//     "image_fps" is per connection: each client chooses the frame rate of the rate-limited
//     channels, the images);
//   - the server sends binary Message Data frames: opcode 0x01, uint32 subscription id, uint64
//     timestamp (ns), payload (little-endian).
// Bad input: a frame that is not a JSON object with a string "op", a binary frame (the server
// has no clientPublish), or a frame over 64 KiB closes the connection (policy error / too big);
// an unknown channel, a reused subscription id or an unknown op gets a status error and the
// connection stays. More than max_clients connections: HTTP 503.
// Never blocking the producer: each client has a bounded queue (bytes); when it is full, the
// oldest data frames are dropped (counted), never the control messages; a client with more than a
// quarter of its queue waiting is not due rate-limited frames (images) until it catches up; a
// client whose write has not completed for stall_timeout_s is disconnected.
//
// Threading: every member except the constructor, start(), stop(), port() and post() must be
// called on the server's own thread (from a periodic handler or a post()ed function).
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace rgbdflow::view {

struct StaticFile {
  std::string content_type;
  std::string body;
};

struct ServerOptions {
  std::string address = "127.0.0.1";
  unsigned short port = 8765;  // 0: a free port (port() says which)
  std::string name = "rgbdflow";
  std::size_t max_clients = 32;
  std::size_t client_queue_bytes = std::size_t{8} << 20;  // per client; oldest data dropped beyond
  // Replies and status messages are never dropped: a client with more than this waiting for it
  // (it sends requests but does not read) is closed as bad input.
  std::size_t control_queue_bytes = std::size_t{1} << 20;
  double stall_timeout_s = 5.0;                           // a write pending longer closes the client
  double default_image_fps = 5.0;                         // "image_fps" until a client sets its own
  double max_image_fps = 30.0;
  std::map<std::string, StaticFile> files;  // path ("/" included) -> file
  bool low_priority = true;                 // the server thread runs at nice +19 (Linux)
};

struct ChannelSpec {
  std::string topic;
  std::string schema_name;
  std::string schema;         // JSON Schema, as a string
  bool rate_limited = false;  // sent to each client at most at its image_fps
};

struct ServerCounters {
  std::uint64_t connections = 0, rejected = 0, closed_bad_input = 0, closed_stalled = 0;
  std::uint64_t messages_sent = 0, messages_dropped = 0;
};

class FoxgloveServer {
 public:
  using Clock = std::chrono::steady_clock;

  // Binds and listens (throws std::runtime_error naming the address and the system's reason);
  // nothing is served before start().
  explicit FoxgloveServer(ServerOptions options);
  ~FoxgloveServer();  // stop()
  FoxgloveServer(const FoxgloveServer&) = delete;
  FoxgloveServer& operator=(const FoxgloveServer&) = delete;

  unsigned short port() const;
  const std::string& address() const;

  // Before start(): channels (ids from 1, in order) and a handler the server thread calls every
  // `period` (publishing happens there).
  std::uint32_t add_channel(ChannelSpec spec);
  void on_tick(std::chrono::milliseconds period, std::function<void()> handler);
  // A handler called on the server thread when a client subscribes to a channel (to send it the
  // channel's latest value with send_to, for example).
  void on_subscribe(std::function<void(std::uint32_t channel, std::uint64_t client)> handler);

  void start();
  // Sends every client a status `reason` and a close frame, waits up to about a second for the
  // closes, then stops the thread. Idempotent.
  void stop(const std::string& reason);
  // Runs `f` on the server thread (thread-safe).
  void post(std::function<void()> f);

  // Server thread only.
  bool has_subscribers(std::uint32_t channel) const;
  // A rate-limited channel: some subscriber's own interval has passed.
  bool due(std::uint32_t channel, Clock::time_point now) const;
  // Sends `payload` to the channel's subscribers (rate-limited channels: to those that are due).
  void publish(std::uint32_t channel, std::uint64_t timestamp_ns, std::shared_ptr<const std::string> payload);
  // To one client, when it subscribes to the channel (nothing when it does not or has gone).
  void send_to(std::uint64_t client, std::uint32_t channel, std::uint64_t timestamp_ns,
               std::shared_ptr<const std::string> payload);
  std::size_t client_count() const;
  ServerCounters counters() const;

  struct Impl;

 private:
  std::shared_ptr<Impl> impl_;
};

// Standard base64 (RFC 4648, with padding), for "bytes" fields of JSON-encoded messages.
std::string base64_encode(const unsigned char* data, std::size_t size);
void base64_append(const unsigned char* data, std::size_t size, std::string& out);  // appends to out

}  // namespace rgbdflow::view
