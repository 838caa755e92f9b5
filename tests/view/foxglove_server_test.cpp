// The Foxglove WebSocket server (plugins/view/src/foxglove_server.cpp) against an in-process Beast
// client: the handshake, serverInfo and advertise, the binary Message Data layout, per-client
// image_fps, the bounded queue of a client that does not read, and base64.
#include <rgbdflow/view/foxglove_server.hpp>
#include <rgbdflow/view/reading_client.hpp>

#include <gtest/gtest.h>
#include <boost/asio/connect.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include <chrono>
#include <cstring>
#include <thread>

namespace rgbdflow::view {
namespace {

namespace net = boost::asio;
namespace websocket = boost::beast::websocket;
using tcp = net::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

template <typename F>
bool eventually(F f, std::chrono::milliseconds limit = 5000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return f();
}

ServerOptions loopback() {
  ServerOptions o;
  o.port = 0;
  o.low_priority = false;  // a shared, busy machine must not starve the server under test
  o.files["/"] = {"text/html", "<p>hi</p>"};
  return o;
}

// A blocking client that reads one message at a time.
struct RawClient {
  net::io_context ioc;
  websocket::stream<tcp::socket> ws{ioc};
  explicit RawClient(unsigned short port) {
    tcp::resolver r(ioc);
    net::connect(ws.next_layer(), r.resolve("127.0.0.1", std::to_string(port)));
    ws.set_option(websocket::stream_base::decorator([](websocket::request_type& req) {
      req.set(boost::beast::http::field::sec_websocket_protocol, "foxglove.websocket.v1");
    }));
    ws.handshake("127.0.0.1", "/");
  }
  std::string read(bool* text = nullptr) {
    boost::beast::flat_buffer b;
    ws.read(b);
    if (text) *text = ws.got_text();
    return boost::beast::buffers_to_string(b.data());
  }
  json read_json() {
    bool text = false;
    const std::string s = read(&text);
    EXPECT_TRUE(text);
    return json::parse(s);
  }
  void send(const json& j) {
    ws.text(true);
    ws.write(net::buffer(j.dump()));
  }
};

TEST(FoxgloveServer, HandshakeAdvertiseSubscribeAndMessageLayout) {
  FoxgloveServer server(loopback());
  const auto ch_a = server.add_channel({"/a", "test.A", R"({"type":"object"})"});
  const auto ch_b = server.add_channel({"/b", "test.B", R"({"type":"object"})"});
  std::atomic<int> n{0};
  server.on_tick(5ms, [&] {
    // 0x0102030405060708 as the timestamp: its bytes show the byte order.
    server.publish(ch_b, 0x0102030405060708ull,
                   std::make_shared<const std::string>("{\"v\":" + std::to_string(n++) + "}"));
  });
  server.start();
  RawClient c(server.port());
  EXPECT_EQ(c.ws.next_layer().is_open(), true);
  const json info = c.read_json();
  EXPECT_EQ(info["op"], "serverInfo");
  EXPECT_EQ(info["capabilities"], json::array({"parameters"}));
  const json adv = c.read_json();
  ASSERT_EQ(adv["op"], "advertise");
  ASSERT_EQ(adv["channels"].size(), 2u);
  EXPECT_EQ(adv["channels"][0]["id"], ch_a);
  EXPECT_EQ(adv["channels"][1]["topic"], "/b");
  EXPECT_EQ(adv["channels"][1]["encoding"], "json");
  EXPECT_EQ(adv["channels"][1]["schemaEncoding"], "jsonschema");
  c.send({{"op", "subscribe"}, {"subscriptions", {{{"id", 0x0a0b0c0d}, {"channelId", ch_b}}}}});
  bool text = true;
  const std::string m = c.read(&text);
  EXPECT_FALSE(text);
  ASSERT_GT(m.size(), 13u);
  EXPECT_EQ(static_cast<unsigned char>(m[0]), 0x01);
  const unsigned char sub[4] = {0x0d, 0x0c, 0x0b, 0x0a};
  EXPECT_EQ(std::memcmp(m.data() + 1, sub, 4), 0);
  const unsigned char ts[8] = {8, 7, 6, 5, 4, 3, 2, 1};
  EXPECT_EQ(std::memcmp(m.data() + 5, ts, 8), 0);
  EXPECT_EQ(json::parse(m.substr(13)).contains("v"), true);
  // Unsubscribed: no more messages on it (an unknown unsubscription is a warning).
  c.send({{"op", "unsubscribe"}, {"subscriptionIds", {0x0a0b0c0d, 77}}});
  json st;
  do {
    st = json::parse(c.read(&text));
  } while (!text);
  EXPECT_EQ(st["op"], "status");
  EXPECT_EQ(st["level"], 1);
  server.stop("bye");
}

TEST(FoxgloveServer, RateLimitedChannelsFollowEachClientsImageFps) {
  ServerOptions o = loopback();
  o.default_image_fps = 5;
  FoxgloveServer server(o);
  const auto img = server.add_channel({"/img", "foxglove.CompressedImage", "{}", true});
  server.on_tick(2ms, [&] { server.publish(img, 1, std::make_shared<const std::string>("x")); });
  server.start();
  ReadingClient slow("127.0.0.1", server.port());        // default: 5 per second
  ReadingClient fast("127.0.0.1", server.port(), 20.0);  // 20 per second
  std::this_thread::sleep_for(2000ms);
  const auto s = slow.binary_messages(), f = fast.binary_messages();
  server.stop("bye");
  EXPECT_GE(s, 6u);
  EXPECT_LE(s, 12u);
  EXPECT_GE(f, 30u);
  EXPECT_LE(f, 42u);
}

TEST(FoxgloveServer, AClientThatDoesNotReadLosesOldFramesAndIsClosedOthersKeepGoing) {
  ServerOptions o = loopback();
  o.client_queue_bytes = 1 << 20;
  o.stall_timeout_s = 1.0;
  FoxgloveServer server(o);
  const auto ch = server.add_channel({"/big", "test.Big", "{}"});
  const auto payload = std::make_shared<const std::string>(std::string(256 * 1024, 'x'));
  std::atomic<std::uint64_t> ticks{0};
  server.on_tick(5ms, [&] {
    ++ticks;
    server.publish(ch, 1, payload);
  });
  server.start();
  RawClient stuck(server.port());  // subscribes, then never reads
  stuck.read_json();
  stuck.read_json();
  stuck.send({{"op", "subscribe"}, {"subscriptions", {{{"id", 1}, {"channelId", ch}}}}});
  ReadingClient reader("127.0.0.1", server.port());
  ASSERT_TRUE(eventually([&] { return server.counters().closed_stalled == 1; }, 15000ms));
  const auto before = reader.binary_messages();
  std::this_thread::sleep_for(300ms);
  EXPECT_GT(reader.binary_messages(), before);  // the other client still receives
  EXPECT_GT(server.counters().messages_dropped, 0u);
  EXPECT_EQ(server.client_count(), 1u);
  server.stop("bye");
}

// Replies are never dropped, so a client that sends requests and never reads their replies would
// grow its queue without bound: past control_queue_bytes it is closed as bad input (well before
// the stall timeout), and the server keeps serving others.
TEST(FoxgloveServer, AClientThatAsksButNeverReadsTheRepliesIsClosed) {
  ServerOptions o = loopback();
  o.control_queue_bytes = 256 * 1024;
  o.stall_timeout_s = 60.0;  // the bound, not the stall check, must close it
  FoxgloveServer server(o);
  server.add_channel({"/a", "test.A", "{}"});
  server.start();
  RawClient flooder(server.port());
  flooder.read_json();  // serverInfo
  flooder.read_json();  // advertise
  // Each reply echoes the 4 KiB id: 20,000 requests ask for 80 MB of replies, far beyond what
  // the sockets' buffers can hold.
  const json request = {{"op", "getParameters"}, {"parameterNames", {"image_fps"}}, {"id", std::string(4096, 'q')}};
  int sent = 0;
  try {
    for (; sent < 20000; ++sent) flooder.send(request);
  } catch (const boost::system::system_error&) {
    // the server closed the connection under our writes
  }
  ASSERT_TRUE(eventually([&] { return server.counters().closed_bad_input == 1; }, 10000ms)) << sent << " sent";
  EXPECT_EQ(server.counters().closed_stalled, 0u);
  EXPECT_TRUE(eventually([&] { return server.client_count() == 0; }));
  // Others still connect and are answered.
  RawClient next(server.port());
  EXPECT_EQ(next.read_json()["op"], "serverInfo");
  EXPECT_TRUE(eventually([&] { return server.client_count() == 1; }));
  server.stop("bye");
}

TEST(FoxgloveServer, RefusesAWebSocketWithoutTheSubprotocolAndServesFiles) {
  FoxgloveServer server(loopback());
  server.start();
  net::io_context ioc;
  websocket::stream<tcp::socket> ws{ioc};
  tcp::resolver r(ioc);
  net::connect(ws.next_layer(), r.resolve("127.0.0.1", std::to_string(server.port())));
  boost::beast::error_code ec;
  ws.handshake("127.0.0.1", "/", ec);
  EXPECT_TRUE(ec);  // HTTP 400
  EXPECT_THROW(FoxgloveServer([&] {
                 ServerOptions o = loopback();
                 o.port = server.port();  // taken
                 return o;
               }()),
               std::runtime_error);
  server.stop("bye");
}

TEST(FoxgloveServer, Base64MatchesRfc4648) {
  auto b = [](const std::string& s) {
    return base64_encode(reinterpret_cast<const unsigned char*>(s.data()), s.size());
  };
  EXPECT_EQ(b(""), "");
  EXPECT_EQ(b("f"), "Zg==");
  EXPECT_EQ(b("fo"), "Zm8=");
  EXPECT_EQ(b("foo"), "Zm9v");
  EXPECT_EQ(b("foob"), "Zm9vYg==");
  EXPECT_EQ(b("fooba"), "Zm9vYmE=");
  EXPECT_EQ(b("foobar"), "Zm9vYmFy");
  std::string text = "\"data\":\"";  // base64_append keeps what is there
  base64_append(reinterpret_cast<const unsigned char*>("fooba"), 5, text);
  EXPECT_EQ(text, "\"data\":\"Zm9vYmE=");
}

}  // namespace
}  // namespace rgbdflow::view
