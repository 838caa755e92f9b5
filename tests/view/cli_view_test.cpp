// rgbdflow run --view: bad addresses and a taken port are bad input (exit 2, one clear line), the
// view node is added and wired (rgbdflow run ... --view with a few frames, the URL printed), and a
// graph that already has a view.server node refuses --view; a bare --view before the graph.
#include "../e2e/cli_util.hpp"

#include <gtest/gtest.h>
#include <boost/asio/ip/tcp.hpp>

#include <fstream>

namespace {

using e2e::rgbdflow;
namespace fs = std::filesystem;

const std::string kRun = "run graphs/five_kinect.json --frames 5 -q --set trajectory.plots=false --out ";

fs::path out_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rgbdflow_view_cli_" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  return d;
}

TEST(CliView, BadAddressesAreBadInput) {
  for (const std::string bad :
       {"nonsense:80", "127.0.0.1:99999", "127.0.0.1:abc", "999.1.1.1:80", "127.0.0.1:", "[::1", "1.2.3.4:5:6"}) {
    const auto r = rgbdflow(kRun + out_dir("bad").string() + " --view '" + bad + "'");
    EXPECT_EQ(r.code, 2) << bad << "\n" << r.output;
    EXPECT_NE(r.output.find("--view"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("expected ADDR:PORT"), std::string::npos) << r.output;
  }
}

TEST(CliView, ATakenPortIsBadInput) {
  boost::asio::io_context ioc;
  boost::asio::ip::tcp::acceptor a(ioc, {boost::asio::ip::make_address("127.0.0.1"), 0});
  const auto port = a.local_endpoint().port();
  const auto r = rgbdflow(kRun + out_dir("taken").string() + " --view 127.0.0.1:" + std::to_string(port));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("cannot listen on 127.0.0.1:" + std::to_string(port)), std::string::npos) << r.output;
}

TEST(CliView, AddsAWiredViewNodeAndPrintsItsUrl) {
  const fs::path out = out_dir("ok");
  const auto r = rgbdflow(kRun + out.string() + " --view :0 --set view.url_file=url.txt");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("view: http://127.0.0.1:"), std::string::npos) << r.output;
  const std::string url = e2e::read_file(out / "url.txt");
  EXPECT_EQ(url.rfind("http://127.0.0.1:", 0), 0u) << url;
  EXPECT_NE(r.output.find(url.substr(0, url.size() - 1)), std::string::npos);
  // The view ran as a node of the graph, once per tick.
  const std::string stats = e2e::read_file(out / "stats.json");
  EXPECT_NE(stats.find("\"view\": {\n      \"count\": 5"), std::string::npos) << stats;
}

// --view's value is optional: right before the graph it is a bare --view, the graph stays the graph.
TEST(CliView, ABareViewBeforeTheGraphLeavesTheGraphAlone) {
  const fs::path out = out_dir("bare");
  const auto r = rgbdflow("run --view graphs/five_kinect.json --frames 5 -q --set trajectory.plots=false "
                          "--set view.port=0 --set view.url_file=url.txt --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(e2e::read_file(out / "url.txt").rfind("http://127.0.0.1:", 0), 0u);
  EXPECT_NE(e2e::read_file(out / "stats.json").find("\"view\": {\n      \"count\": 5"), std::string::npos);
}

TEST(CliView, AGraphWithAViewNodeRefusesViewAndRunsItsOwn) {
  const fs::path dir = out_dir("graph");
  fs::create_directories(dir);
  const fs::path g = dir / "g.json";
  std::ofstream(g) << R"({"extends": ")" << (e2e::kSource / "graphs/five_kinect.json").string() << R"(",
    "nodes": [{"id": "live", "stage": "view.server", "params": {"port": 0}}],
    "edges": ["fusion.fused -> live.fused"]})";
  auto r = rgbdflow("run " + g.string() + " --frames 3 -q --out " + (dir / "o").string() + " --view");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("already has a view.server node 'live'"), std::string::npos) << r.output;
  r = rgbdflow("run " + g.string() + " --frames 3 -q --set trajectory.plots=false --out " + (dir / "o").string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("view: http://127.0.0.1:"), std::string::npos) << r.output;
}

}  // namespace
