// rgbdflow/view/reading_client.hpp: a small Foxglove WebSocket client (Boost.Beast, blocking, on a
// thread of its own) that subscribes to every advertised channel, optionally asks for its own
// image_fps, and reads everything: the "one client connected" of the benchmark
// (bench/pipeline) and the server's tests. Header-only.
#pragma once

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace rgbdflow::view {

class ReadingClient {
 public:
  // Connects to ws://host:port/ and starts reading; throws when the handshake fails.
  ReadingClient(const std::string& host, unsigned short port, double image_fps = 0.0) : ws_(ioc_) {
    namespace net = boost::asio;
    using tcp = net::ip::tcp;
    tcp::resolver resolver(ioc_);
    net::connect(ws_.next_layer(), resolver.resolve(host, std::to_string(port)));
    ws_.set_option(boost::beast::websocket::stream_base::decorator([](boost::beast::websocket::request_type& req) {
      req.set(boost::beast::http::field::sec_websocket_protocol, "foxglove.websocket.v1");
    }));
    ws_.handshake(host + ":" + std::to_string(port), "/");
    image_fps_ = image_fps;
    thread_ = std::thread([this] { loop(); });
  }
  ~ReadingClient() { close(); }
  ReadingClient(const ReadingClient&) = delete;
  ReadingClient& operator=(const ReadingClient&) = delete;

  void close() {
    if (!thread_.joinable()) return;
    boost::beast::error_code ec;
    ws_.next_layer().shutdown(boost::asio::ip::tcp::socket::shutdown_both, ec);
    thread_.join();
    ws_.next_layer().close(ec);
  }

  std::uint64_t binary_messages() const { return binary_.load(); }
  std::uint64_t bytes() const { return bytes_.load(); }
  std::size_t channels() const { return channels_.load(); }
  std::vector<nlohmann::json> json_messages() const {
    std::lock_guard lock(mutex_);
    return json_;
  }

 private:
  void loop() {
    boost::beast::flat_buffer buf;
    boost::beast::error_code ec;
    while (true) {
      ws_.read(buf, ec);
      if (ec) return;
      bytes_ += buf.size();
      if (!ws_.got_text()) {
        ++binary_;
      } else {
        const auto j = nlohmann::json::parse(boost::beast::buffers_to_string(buf.data()), nullptr, false);
        {
          std::lock_guard lock(mutex_);
          json_.push_back(j);
        }
        if (j.is_object() && j.value("op", "") == "advertise") {
          nlohmann::json subs = nlohmann::json::array();
          for (const auto& c : j["channels"]) subs.push_back({{"id", c["id"]}, {"channelId", c["id"]}});
          channels_ += subs.size();
          ws_.text(true);
          if (image_fps_ > 0)
            ws_.write(boost::asio::buffer(nlohmann::json{
                          {"op", "setParameters"}, {"parameters", {{{"name", "image_fps"}, {"value", image_fps_}}}}}
                                              .dump()),
                      ec);
          if (!ec)
            ws_.write(boost::asio::buffer(nlohmann::json{{"op", "subscribe"}, {"subscriptions", subs}}.dump()), ec);
          if (ec) return;
        }
      }
      buf.consume(buf.size());
    }
  }

  boost::asio::io_context ioc_;
  boost::beast::websocket::stream<boost::asio::ip::tcp::socket> ws_;
  double image_fps_ = 0.0;
  std::thread thread_;
  std::atomic<std::uint64_t> binary_{0}, bytes_{0};
  std::atomic<std::size_t> channels_{0};
  mutable std::mutex mutex_;
  std::vector<nlohmann::json> json_;
};

}  // namespace rgbdflow::view
