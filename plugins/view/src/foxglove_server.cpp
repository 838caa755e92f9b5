// The Foxglove WebSocket server; contract in rgbdflow/view/foxglove_server.hpp.
#include <rgbdflow/view/foxglove_server.hpp>

#include <fmt/format.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <pthread.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#include <algorithm>
#include <array>
#include <atomic>
#include <cstdio>
#include <deque>
#include <limits>
#include <stdexcept>
#include <thread>

namespace rgbdflow::view {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using nlohmann::json;

namespace {

constexpr const char* kSubprotocol = "foxglove.websocket.v1";
constexpr std::size_t kMaxClientMessage = 64 * 1024;

bool offers_subprotocol(beast::string_view header) {
  std::string_view h(header.data(), header.size());
  while (!h.empty()) {
    const auto comma = h.find(',');
    std::string_view item = h.substr(0, comma);
    while (!item.empty() && (item.front() == ' ' || item.front() == '\t')) item.remove_prefix(1);
    while (!item.empty() && (item.back() == ' ' || item.back() == '\t')) item.remove_suffix(1);
    if (item == kSubprotocol) return true;
    if (comma == std::string_view::npos) break;
    h.remove_prefix(comma + 1);
  }
  return false;
}

void put_le(std::string& s, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

// A frame queued for one client: a text control message (body only) or a binary Message Data
// frame (13-byte header of this client's subscription, then the payload shared by all clients).
struct Frame {
  bool text = true;
  bool droppable = false;
  std::string header;
  std::shared_ptr<const std::string> body;
  std::size_t size() const { return header.size() + (body ? body->size() : 0); }
};

class WsSession;

// The counters, written on the server thread and read from any (FoxgloveServer::counters()).
struct AtomicCounters {
  std::atomic<std::uint64_t> connections{0}, rejected{0}, closed_bad_input{0}, closed_stalled{0};
  std::atomic<std::uint64_t> messages_sent{0}, messages_dropped{0};
  ServerCounters snapshot() const {
    return {connections.load(), rejected.load(), closed_bad_input.load(), closed_stalled.load(),
            messages_sent.load(), messages_dropped.load()};
  }
};

}  // namespace

struct FoxgloveServer::Impl {
  ServerOptions options;
  net::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  net::steady_timer tick_timer{ioc};
  net::steady_timer stop_timer{ioc};
  std::thread thread;
  std::vector<ChannelSpec> channels;  // channel id = index + 1
  std::vector<int> subscribers;       // per channel
  std::chrono::milliseconds tick_period{20};
  std::function<void()> tick_handler;
  std::function<void(std::uint32_t, std::uint64_t)> subscribe_handler;
  std::map<std::uint64_t, std::shared_ptr<WsSession>> sessions;
  std::uint64_t next_client = 1;
  std::size_t pending_upgrades = 0;
  bool started = false, stopping = false, stopped = false;
  std::string session_id;
  AtomicCounters counters;
  std::atomic<std::size_t> client_count{0};  // sessions.size(), for other threads
  std::string server_info, advertise;

  void sessions_changed() { client_count.store(sessions.size()); }

  void accept();
  void arm_tick();
  void remove(std::uint64_t id);
  void begin_stop(const std::string& reason);
};

namespace {

// The slowest image rate a client may ask for (setParameters image_fps), frames/s.
constexpr double kMinImageFps = 1.0 / 60.0;

class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(tcp::socket socket, FoxgloveServer::Impl& server, std::uint64_t id)
      : ws_(std::move(socket)), server_(server), id_(id), image_fps_(server.options.default_image_fps) {}

  std::uint64_t id() const { return id_; }

  void start(http::request<http::string_body> req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& res) {
      res.set(http::field::sec_websocket_protocol, kSubprotocol);
      res.set(http::field::server, "rgbdflow view");
    }));
    ws_.read_message_max(kMaxClientMessage);
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
  }

  // A subscription of this client to `channel`, or nullptr.
  const std::uint32_t* subscription_of(std::uint32_t channel) const {
    auto it = by_channel_.find(channel);
    return it == by_channel_.end() ? nullptr : &it->second;
  }

  bool due(std::uint32_t channel, FoxgloveServer::Clock::time_point now) const {
    if (!subscription_of(channel) || closing_) return false;
    // A client that is not keeping up (a quarter of its queue is waiting) gets no rate-limited
    // frames until it has caught up: they would only be dropped, after costing their encoding.
    if (queued_bytes_ > server_.options.client_queue_bytes / 4) return false;
    auto it = last_sent_.find(channel);
    return it == last_sent_.end() || now - it->second >= interval();
  }

  void send_data(std::uint32_t channel, std::uint64_t timestamp_ns, const std::shared_ptr<const std::string>& payload,
                 FoxgloveServer::Clock::time_point now) {
    const std::uint32_t* sub = subscription_of(channel);
    if (!sub || closing_) return;
    last_sent_[channel] = now;
    Frame f;
    f.text = false;
    f.droppable = true;
    f.header.reserve(13);
    f.header.push_back(0x01);
    put_le(f.header, *sub, 4);
    put_le(f.header, timestamp_ns, 8);
    f.body = payload;
    enqueue(std::move(f));
  }

  void send_json(const json& j) { send_text(std::make_shared<const std::string>(j.dump())); }
  void send_text(std::shared_ptr<const std::string> s) {
    if (closing_) return;
    Frame f;
    f.body = std::move(s);
    enqueue(std::move(f));
  }
  void status(int level, const std::string& message) {
    send_json({{"op", "status"}, {"level", level}, {"message", message}});
  }

  // Sends what is queued, then a close frame with `code` and `reason`.
  void close_after_flush(websocket::close_code code, const std::string& reason) {
    if (closing_) return;
    close_reason_ = websocket::close_reason(code, reason);
    closing_ = true;
    flush();
  }

  // Closes the socket now (a stalled client): pending operations end with operation_aborted.
  void abort() {
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ec);
    beast::get_lowest_layer(ws_).close();
  }

  bool stalled(FoxgloveServer::Clock::time_point now, double timeout_s) const {
    return (writing_ || close_started_) && std::chrono::duration<double>(now - write_started_).count() > timeout_s;
  }

  void unsubscribe_all() {
    for (const auto& [sub, channel] : subs_) --server_.subscribers[channel - 1];
    subs_.clear();
    by_channel_.clear();
  }

 private:
  std::chrono::nanoseconds interval() const {
    return std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / std::max(image_fps_, kMinImageFps)));
  }

  void on_accept(beast::error_code ec) {
    --server_.pending_upgrades;
    if (ec || server_.stopping) {
      if (server_.stopping && !ec) {
        // The run ended during the handshake: say so and close.
        server_.sessions[id_] = shared_from_this();
        server_.sessions_changed();
        status(0, "run finished");
        close_after_flush(websocket::close_code::going_away, "run finished");
        read();
        return;
      }
      return;
    }
    server_.sessions[id_] = shared_from_this();
    server_.sessions_changed();
    ++server_.counters.connections;
    send_text(std::make_shared<const std::string>(server_.server_info));
    send_text(std::make_shared<const std::string>(server_.advertise));
    read();
  }

  void read() {
    ws_.async_read(rbuf_, [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

  void on_read(beast::error_code ec) {
    if (ec) {
      if (ec == websocket::error::message_too_big) ++server_.counters.closed_bad_input;
      gone();
      return;
    }
    if (closing_) {  // draining until the peer answers the close
      rbuf_.consume(rbuf_.size());
      read();
      return;
    }
    if (!ws_.got_text()) {
      bad("binary messages are not accepted (this server has no clientPublish capability)");
      return;
    }
    const std::string text = beast::buffers_to_string(rbuf_.data());
    rbuf_.consume(rbuf_.size());
    json msg = json::parse(text, nullptr, false);
    if (msg.is_discarded() || !msg.is_object() || !msg.contains("op") || !msg["op"].is_string()) {
      bad("not a JSON object with a string \"op\"");
      return;
    }
    handle(msg);
    read();  // also while closing: the close handshake completes through a read
  }

  void bad(const std::string& why) {
    ++server_.counters.closed_bad_input;
    status(2, "closing: " + why);
    close_after_flush(websocket::close_code::policy_error, why.substr(0, 120));
    read();
  }

  static bool as_u32(const json& j, std::uint32_t& out) {
    if (!j.is_number_integer() && !j.is_number_unsigned()) return false;
    if (j.is_number_integer() && j.get<std::int64_t>() < 0) return false;
    const auto v = j.get<std::uint64_t>();
    if (v > std::numeric_limits<std::uint32_t>::max()) return false;
    out = static_cast<std::uint32_t>(v);
    return true;
  }

  void handle(const json& msg) {
    const std::string op = msg["op"].get<std::string>();
    if (op == "subscribe") {
      if (!msg.contains("subscriptions") || !msg["subscriptions"].is_array()) {
        status(2, "subscribe: \"subscriptions\" must be an array");
        return;
      }
      for (const json& s : msg["subscriptions"]) {
        std::uint32_t id = 0, channel = 0;
        if (!s.is_object() || !s.contains("id") || !s.contains("channelId") || !as_u32(s["id"], id) ||
            !as_u32(s["channelId"], channel)) {
          status(2, "subscribe: each subscription must be {\"id\": uint32, \"channelId\": uint32}");
          continue;
        }
        if (channel == 0 || channel > server_.channels.size()) {
          status(2, fmt::format("subscribe: unknown channel {}", channel));
          continue;
        }
        if (subs_.count(id)) {
          status(2, fmt::format("subscribe: subscription id {} is already in use", id));
          continue;
        }
        if (by_channel_.count(channel)) {
          status(2, fmt::format("subscribe: channel {} is already subscribed (one subscription per channel)", channel));
          continue;
        }
        subs_[id] = channel;
        by_channel_[channel] = id;
        ++server_.subscribers[channel - 1];
        if (server_.subscribe_handler) server_.subscribe_handler(channel, id_);
      }
    } else if (op == "unsubscribe") {
      if (!msg.contains("subscriptionIds") || !msg["subscriptionIds"].is_array()) {
        status(2, "unsubscribe: \"subscriptionIds\" must be an array");
        return;
      }
      for (const json& s : msg["subscriptionIds"]) {
        std::uint32_t id = 0;
        auto it = as_u32(s, id) ? subs_.find(id) : subs_.end();
        if (it == subs_.end()) {
          status(1, fmt::format("unsubscribe: no subscription {}", s.dump()));
          continue;
        }
        --server_.subscribers[it->second - 1];
        by_channel_.erase(it->second);
        last_sent_.erase(it->second);
        subs_.erase(it);
      }
    } else if (op == "getParameters") {
      bool want = true;
      if (msg.contains("parameterNames") && msg["parameterNames"].is_array() && !msg["parameterNames"].empty()) {
        want = false;
        for (const json& n : msg["parameterNames"])
          if (n.is_string() && n.get<std::string>() == "image_fps") want = true;
      }
      send_parameters(want, msg);
    } else if (op == "setParameters") {
      if (!msg.contains("parameters") || !msg["parameters"].is_array()) {
        status(2, "setParameters: \"parameters\" must be an array");
        return;
      }
      for (const json& p : msg["parameters"]) {
        if (!p.is_object() || !p.contains("name") || !p["name"].is_string()) {
          status(2, "setParameters: each parameter must be {\"name\": string, \"value\": ...}");
          continue;
        }
        const std::string name = p["name"].get<std::string>();
        if (name != "image_fps") {
          status(2, fmt::format("setParameters: unknown parameter '{}' (this server has image_fps)", name));
          continue;
        }
        // At least one frame a minute: 1e9 / image_fps must stay a sane int64 interval (1e-12
        // overflowed it, and the rate limit was gone).
        const double max = server_.options.max_image_fps;
        if (!p.contains("value") || !p["value"].is_number() || !(p["value"].get<double>() >= kMinImageFps) ||
            p["value"].get<double>() > max) {
          status(2, fmt::format("setParameters: image_fps must be a number in [{}, {}]", kMinImageFps, max));
          continue;
        }
        image_fps_ = p["value"].get<double>();
      }
      if (msg.contains("id")) send_parameters(true, msg);
    } else {
      status(2, fmt::format("unsupported op '{}'", op));
    }
  }

  void send_parameters(bool include, const json& request) {
    json reply = {{"op", "parameterValues"}, {"parameters", json::array()}};
    if (include) reply["parameters"].push_back({{"name", "image_fps"}, {"value", image_fps_}, {"type", "float64"}});
    if (request.contains("id") && request["id"].is_string()) reply["id"] = request["id"];
    send_json(reply);
  }

  void enqueue(Frame f) {
    queued_bytes_ += f.size();
    if (!f.droppable) control_bytes_ += f.size();
    queue_.push_back(std::move(f));
    if (control_bytes_ > server_.options.control_queue_bytes) {
      // It asks but does not read the answers: those cannot be dropped, so the client goes.
      ++server_.counters.closed_bad_input;
      queue_.clear();
      queued_bytes_ = control_bytes_ = 0;
      closing_ = true;
      abort();  // the pending read and write end with an error: gone()
      return;
    }
    // Drop the oldest data frames beyond the bound; control messages stay.
    for (auto it = queue_.begin(); queued_bytes_ > server_.options.client_queue_bytes && it != queue_.end();) {
      if (it->droppable) {
        queued_bytes_ -= it->size();
        it = queue_.erase(it);
        ++server_.counters.messages_dropped;
      } else {
        ++it;
      }
    }
    flush();
  }

  void flush() {
    if (writing_ || close_started_) return;
    if (queue_.empty()) {
      if (closing_) {
        close_started_ = true;
        write_started_ = FoxgloveServer::Clock::now();
        ws_.async_close(close_reason_, [self = shared_from_this()](beast::error_code) {});
      }
      return;
    }
    current_ = std::move(queue_.front());
    queue_.pop_front();
    queued_bytes_ -= current_.size();
    if (!current_.droppable) control_bytes_ -= current_.size();
    writing_ = true;
    write_started_ = FoxgloveServer::Clock::now();
    ws_.text(current_.text);
    auto done = [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); };
    if (current_.header.empty()) {
      ws_.async_write(net::buffer(*current_.body), std::move(done));
    } else {
      const std::array<net::const_buffer, 2> bufs{net::buffer(current_.header), net::buffer(*current_.body)};
      ws_.async_write(bufs, std::move(done));
    }
  }

  void on_write(beast::error_code ec) {
    writing_ = false;
    current_ = Frame{};
    if (ec) {
      gone();
      return;
    }
    ++server_.counters.messages_sent;
    flush();
  }

  void gone() {
    if (removed_) return;
    removed_ = true;
    unsubscribe_all();
    queue_.clear();
    queued_bytes_ = control_bytes_ = 0;
    server_.remove(id_);
  }

  websocket::stream<beast::tcp_stream> ws_;
  FoxgloveServer::Impl& server_;
  std::uint64_t id_;
  double image_fps_;
  beast::flat_buffer rbuf_;
  std::map<std::uint32_t, std::uint32_t> subs_;        // subscription id -> channel
  std::map<std::uint32_t, std::uint32_t> by_channel_;  // channel -> subscription id
  std::map<std::uint32_t, FoxgloveServer::Clock::time_point> last_sent_;
  std::deque<Frame> queue_;
  std::size_t queued_bytes_ = 0;
  std::size_t control_bytes_ = 0;  // of queued_bytes_: frames that are never dropped
  Frame current_;
  bool writing_ = false, closing_ = false, close_started_ = false, removed_ = false;
  FoxgloveServer::Clock::time_point write_started_{};
  websocket::close_reason close_reason_;
};

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, FoxgloveServer::Impl& server) : stream_(std::move(socket)), server_(server) {}

  void run() {
    parser_.emplace();
    parser_->header_limit(16 * 1024);
    parser_->body_limit(16 * 1024);
    stream_.expires_after(std::chrono::seconds(10));
    http::async_read(stream_, buffer_, *parser_,
                     [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

 private:
  void on_read(beast::error_code ec) {
    if (ec) return;  // closed, timed out or not HTTP: the socket closes with this session
    http::request<http::string_body> req = parser_->release();
    if (websocket::is_upgrade(req)) {
      if (!offers_subprotocol(req[http::field::sec_websocket_protocol])) {
        ++server_.counters.rejected;
        respond(req, http::status::bad_request, "text/plain",
                "this WebSocket server speaks the Foxglove WebSocket protocol: offer the subprotocol "
                "foxglove.websocket.v1\n",
                false);
        return;
      }
      if (server_.stopping || server_.sessions.size() + server_.pending_upgrades >= server_.options.max_clients) {
        ++server_.counters.rejected;
        respond(req, http::status::service_unavailable, "text/plain",
                server_.stopping ? "the run has finished\n" : "too many clients\n", false);
        return;
      }
      stream_.expires_never();
      ++server_.pending_upgrades;
      auto ws = std::make_shared<WsSession>(stream_.release_socket(), server_, server_.next_client++);
      ws->start(std::move(req));
      return;
    }
    if (req.method() != http::verb::get && req.method() != http::verb::head) {
      respond(req, http::status::method_not_allowed, "text/plain", "only GET\n", req.keep_alive());
      return;
    }
    std::string path(req.target());
    if (auto q = path.find('?'); q != std::string::npos) path.resize(q);
    auto it = server_.options.files.find(path);
    if (it == server_.options.files.end()) {
      respond(req, http::status::not_found, "text/plain", "not found\n", req.keep_alive());
      return;
    }
    respond(req, http::status::ok, it->second.content_type, it->second.body, req.keep_alive());
  }

  void respond(const http::request<http::string_body>& req, http::status status, const std::string& type,
               const std::string& body, bool keep_alive) {
    auto res = std::make_shared<http::response<http::string_body>>(status, req.version());
    res->set(http::field::server, "rgbdflow view");
    res->set(http::field::content_type, type);
    res->set(http::field::cache_control, "no-store");
    res->keep_alive(keep_alive);
    if (req.method() != http::verb::head) res->body() = body;
    res->prepare_payload();
    if (req.method() == http::verb::head) res->content_length(body.size());
    stream_.expires_after(std::chrono::seconds(10));
    http::async_write(stream_, *res, [self = shared_from_this(), res, keep_alive](beast::error_code ec, std::size_t) {
      if (ec) return;
      if (keep_alive && !self->server_.stopping) {
        self->run();
      } else {
        beast::error_code ignored;
        self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
      }
    });
  }

  beast::tcp_stream stream_;
  FoxgloveServer::Impl& server_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
};

}  // namespace

void FoxgloveServer::Impl::accept() {
  acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
    if (stopping || !acceptor.is_open()) return;
    if (!ec) std::make_shared<HttpSession>(std::move(socket), *this)->run();
    accept();
  });
}

void FoxgloveServer::Impl::arm_tick() {
  tick_timer.expires_after(tick_period);
  tick_timer.async_wait([this](beast::error_code ec) {
    if (ec || stopping) return;
    const auto now = Clock::now();
    std::vector<std::shared_ptr<WsSession>> stalled;
    for (auto& [id, s] : sessions)
      if (s->stalled(now, options.stall_timeout_s)) stalled.push_back(s);
    for (auto& s : stalled) {
      ++counters.closed_stalled;
      s->unsubscribe_all();
      sessions.erase(s->id());
      sessions_changed();
      s->abort();
    }
    if (tick_handler) tick_handler();
    arm_tick();
  });
}

void FoxgloveServer::Impl::remove(std::uint64_t id) {
  sessions.erase(id);
  sessions_changed();
  if (stopping && sessions.empty() && pending_upgrades == 0) ioc.stop();
}

void FoxgloveServer::Impl::begin_stop(const std::string& reason) {
  if (stopping) return;
  stopping = true;
  beast::error_code ec;
  acceptor.close(ec);
  tick_timer.cancel();
  auto all = sessions;
  for (auto& [id, s] : all) {
    s->status(0, reason);
    s->close_after_flush(websocket::close_code::going_away, reason);
  }
  if (sessions.empty() && pending_upgrades == 0) {
    ioc.stop();
    return;
  }
  stop_timer.expires_after(std::chrono::milliseconds(1000));
  stop_timer.async_wait([this](beast::error_code) { ioc.stop(); });
}

FoxgloveServer::FoxgloveServer(ServerOptions options) : impl_(std::make_shared<Impl>()) {
  impl_->options = std::move(options);
  Impl& m = *impl_;
  beast::error_code ec;
  const auto addr = net::ip::make_address(m.options.address, ec);
  if (ec) throw std::runtime_error(fmt::format("'{}' is not an IP address", m.options.address));
  const tcp::endpoint ep(addr, m.options.port);
  const std::string where = fmt::format("{}:{}", m.options.address, m.options.port);
  m.acceptor.open(ep.protocol(), ec);
  if (!ec) m.acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) m.acceptor.bind(ep, ec);
  if (!ec) m.acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) throw std::runtime_error(fmt::format("cannot listen on {}: {}", where, ec.message()));
  m.session_id = std::to_string(
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

FoxgloveServer::~FoxgloveServer() { stop("server stopped"); }

unsigned short FoxgloveServer::port() const {
  beast::error_code ec;
  return impl_->acceptor.local_endpoint(ec).port();
}
const std::string& FoxgloveServer::address() const { return impl_->options.address; }

std::uint32_t FoxgloveServer::add_channel(ChannelSpec spec) {
  if (impl_->started) throw std::logic_error("FoxgloveServer::add_channel after start()");
  impl_->channels.push_back(std::move(spec));
  impl_->subscribers.push_back(0);
  return static_cast<std::uint32_t>(impl_->channels.size());
}

void FoxgloveServer::on_tick(std::chrono::milliseconds period, std::function<void()> handler) {
  impl_->tick_period = period;
  impl_->tick_handler = std::move(handler);
}

void FoxgloveServer::on_subscribe(std::function<void(std::uint32_t, std::uint64_t)> handler) {
  impl_->subscribe_handler = std::move(handler);
}

void FoxgloveServer::start() {
  Impl& m = *impl_;
  if (m.started) return;
  m.started = true;
  m.server_info = json{
      {"op", "serverInfo"},
      {"name", m.options.name},
      {"capabilities", {"parameters"}},
      {"supportedEncodings", json::array()},
      {"metadata", {{"image_fps", "per connection, setParameters image_fps"}}},
      {"sessionId",
       m.session_id}}.dump();
  json chans = json::array();
  for (std::size_t i = 0; i < m.channels.size(); ++i)
    chans.push_back({{"id", i + 1},
                     {"topic", m.channels[i].topic},
                     {"encoding", "json"},
                     {"schemaName", m.channels[i].schema_name},
                     {"schema", m.channels[i].schema},
                     {"schemaEncoding", "jsonschema"}});
  m.advertise = json{{"op", "advertise"}, {"channels", chans}}.dump();
  m.accept();
  m.arm_tick();
  m.thread = std::thread([&m] {
#ifdef __linux__
    pthread_setname_np(pthread_self(), "rgbdflow-view");  // as top -H and perf show it
    if (m.options.low_priority) setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 19);
#endif
    // A handler that throws (an encoder's exception, memory) must not take the run down with
    // it: the error is logged and the server serves on; after many it stops serving.
    for (int errors = 0;;) {
      try {
        m.ioc.run();
        break;
      } catch (const std::exception& e) {
        std::fprintf(stderr, "view: server error: %s\n", e.what());
      } catch (...) {
        std::fprintf(stderr, "view: server error (unknown exception)\n");
      }
      if (++errors >= 100) {
        std::fprintf(stderr, "view: too many server errors; the view stops, the run goes on\n");
        break;
      }
    }
    m.stopped = true;
  });
}

void FoxgloveServer::stop(const std::string& reason) {
  Impl& m = *impl_;
  if (m.thread.joinable()) {
    net::post(m.ioc, [&m, reason] { m.begin_stop(reason); });
    m.thread.join();
  }
  beast::error_code ec;
  m.acceptor.close(ec);
  m.sessions.clear();
}

void FoxgloveServer::post(std::function<void()> f) { net::post(impl_->ioc, std::move(f)); }

bool FoxgloveServer::has_subscribers(std::uint32_t channel) const {
  return channel >= 1 && channel <= impl_->subscribers.size() && impl_->subscribers[channel - 1] > 0;
}

bool FoxgloveServer::due(std::uint32_t channel, Clock::time_point now) const {
  if (!has_subscribers(channel)) return false;
  for (const auto& [id, s] : impl_->sessions)
    if (s->due(channel, now)) return true;
  return false;
}

void FoxgloveServer::publish(std::uint32_t channel, std::uint64_t timestamp_ns,
                             std::shared_ptr<const std::string> payload) {
  if (!has_subscribers(channel)) return;
  const bool limited = impl_->channels[channel - 1].rate_limited;
  const auto now = Clock::now();
  auto all = impl_->sessions;  // a send may remove a session
  for (auto& [id, s] : all)
    if (!limited || s->due(channel, now)) s->send_data(channel, timestamp_ns, payload, now);
}

void FoxgloveServer::send_to(std::uint64_t client, std::uint32_t channel, std::uint64_t timestamp_ns,
                             std::shared_ptr<const std::string> payload) {
  auto it = impl_->sessions.find(client);
  if (it == impl_->sessions.end()) return;
  auto s = it->second;
  s->send_data(channel, timestamp_ns, payload, Clock::now());
}

std::size_t FoxgloveServer::client_count() const { return impl_->client_count.load(); }
ServerCounters FoxgloveServer::counters() const { return impl_->counters.snapshot(); }

void base64_append(const unsigned char* data, std::size_t size, std::string& out) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  out.reserve(out.size() + (size + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const std::uint32_t v = (std::uint32_t{data[i]} << 16) | (std::uint32_t{data[i + 1]} << 8) | data[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i + 1 == size) {
    const std::uint32_t v = std::uint32_t{data[i]} << 16;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == size) {
    const std::uint32_t v = (std::uint32_t{data[i]} << 16) | (std::uint32_t{data[i + 1]} << 8);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += '=';
  }
}

std::string base64_encode(const unsigned char* data, std::size_t size) {
  std::string out;
  base64_append(data, size, out);
  return out;
}

}  // namespace rgbdflow::view
