// view.server: a live view of the running graph in a web browser, and the Foxglove WebSocket
// protocol for robotics tools (docs/live-view.md).
// Inputs:  fused      FusedEstimate (optional)     the fused track (world frame)
//          truth      GroundTruth (optional)       ground truth; else the one the fused estimate carries
//          estimates  TrackEstimate per camera     each camera's filtered track (camera frame)
//          poses      PoseMeasurement per camera   each camera's markers (drawn on its image)
//          depth      DepthFrame per camera        each camera's depth and registered colour (the tiles)
// Outputs: none (sink). Serves http://ADDRESS:PORT/ (the page) and the Foxglove WebSocket protocol
//          on the same port (channels in docs/live-view.md: /fused, /fused/pose, /truth, /rig,
//          /stats, /cameras/<id>/estimate, /cameras/<id>/image, /cameras/<id>/depth).
// Never slows the run: process() only copies message pointers into a bounded queue (drop-oldest,
// `queue_ticks`); a depth frame is kept only when a client is due an image of that camera. JSON,
// resizing and JPEG encoding happen on the server's own thread (nice +19). A stuck client loses
// frames (its queue is bounded) and is disconnected after 5 s without progress.
// Params:  address        string, default "127.0.0.1"
//          port           integer 0..65535, default 8765 (0: a free port; the URL printed says which)
//          image_width    integer 64..640, default 320 (tiles keep the camera's aspect ratio)
//          image_fps      number, default 5 (each client may set its own with setParameters)
//          jpeg_quality   integer 10..100, default 75
//          depth_min_m, depth_max_m  numbers, default 0.5 and 5 (colour map range of the depth tile)
//          stats_period_s number, default 0.5 (the /stats channel's period)
//          max_clients    integer, default 32
//          queue_ticks    integer, default 16 (ticks waiting for the server thread; oldest dropped)
//          linger_s       number, default 0 (keep serving this long after the run's last tick)
//          url_file       string, default "" (write the page's URL to this file, relative to the
//                         output folder; for scripts that start a run with port 0)
// Example: {"id": "view", "stage": "view.server", "params": {"port": 0}} with edges such as
//          "fusion.fused -> view.fused", "rf_${camera}.estimate -> view.estimates".
#include "web_files.hpp"

#include <rgbdflow/executor.hpp>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/output_file.hpp>
#include <rgbdflow/plugin.hpp>
#include <rgbdflow/view/foxglove_server.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <deque>
#include <mutex>
#include <numbers>
#include <thread>

namespace rgbdflow::view {

namespace {

using nlohmann::json;

json timestamp_json(double stamp) {
  const double s = std::max(0.0, stamp);
  const auto sec = static_cast<std::int64_t>(std::floor(s));
  const auto nsec = static_cast<std::int64_t>(std::llround((s - static_cast<double>(sec)) * 1e9));
  return {{"sec", sec}, {"nsec", std::min<std::int64_t>(nsec, 999999999)}};
}
std::uint64_t stamp_ns(double stamp) { return static_cast<std::uint64_t>(std::llround(std::max(0.0, stamp) * 1e9)); }
json vec_json(const Eigen::Vector3d& v) { return {{"x", v.x()}, {"y", v.y()}, {"z", v.z()}}; }
json quat_json(const Eigen::Quaterniond& q) { return {{"x", q.x()}, {"y", q.y()}, {"z", q.z()}, {"w", q.w()}}; }
json mat3_json(const Eigen::Matrix3d& m) {
  json a = json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a.push_back(m(r, c));
  return a;
}

// JSON Schemas of the channels (what Foxglove tools read to decode the JSON messages).
const json kTime = {{"type", "object"},
                    {"properties", {{"sec", {{"type", "integer"}}}, {"nsec", {{"type", "integer"}}}}}};
const json kVec3 = {
    {"type", "object"},
    {"properties", {{"x", {{"type", "number"}}}, {"y", {{"type", "number"}}}, {"z", {{"type", "number"}}}}}};
const json kQuat = {{"type", "object"},
                    {"properties",
                     {{"x", {{"type", "number"}}},
                      {"y", {{"type", "number"}}},
                      {"z", {{"type", "number"}}},
                      {"w", {{"type", "number"}}}}}};
const json kPose = {{"type", "object"}, {"properties", {{"position", kVec3}, {"orientation", kQuat}}}};
const json kMat3 = {{"type", "array"}, {"items", {{"type", "number"}}}, {"minItems", 9}, {"maxItems", 9}};

std::string schema_of(const std::string& title, json properties) {
  return json{{"title", title}, {"type", "object"}, {"properties", std::move(properties)}}.dump();
}

struct TickRecord {
  std::uint64_t tick = 0;
  double stamp = 0.0;
  std::shared_ptr<const FusedEstimate> fused;
  std::shared_ptr<const GroundTruth> truth;
  std::vector<std::shared_ptr<const TrackEstimate>> estimates;
  std::vector<std::shared_ptr<const PoseMeasurement>> poses;
  std::vector<std::shared_ptr<const DepthFrame>> depth;  // only where an image was asked for
};

}  // namespace

struct ViewOptions {
  std::string address = "127.0.0.1";
  int port = 8765;
  int image_width = 320;
  double image_fps = 5.0;
  int jpeg_quality = 75;
  double depth_min_m = 0.5;
  double depth_max_m = 5.0;
  double stats_period_s = 0.5;
  int max_clients = 32;
  int queue_ticks = 16;
  double linger_s = 0.0;
  std::string url_file;
};

class ViewStage final : public StageOf<ViewOptions> {
 public:
  ~ViewStage() override { shutdown("server stopped"); }

  void declare(StageSpec<ViewOptions>& s) override {
    using O = ViewOptions;
    s.stage("view.server",
            "live view: a web page and the Foxglove WebSocket protocol (poses, rig, camera images, stage statistics)");
    s.optional_input(fused_, "fused", "fused estimate (world frame)");
    s.optional_input(truth_, "truth", "ground truth (else the one the fused estimate carries)");
    s.per_camera_input(estimates_, "estimates", "each camera's filtered track");
    s.per_camera_input(poses_, "poses", "each camera's marker measurement (drawn on its image)");
    // Read on demand: the colour is made whole on the server thread, only for the images due, so
    // the depth stages keep their region-only work (DepthFrame::regions).
    s.per_camera_region_input(depth_, "depth", "each camera's depth and registered colour (its image tiles)");
    s.param("address", &O::address).describe("IP address to listen on (127.0.0.1: this machine only)");
    s.param("port", &O::port)
        .minimum(0)
        .maximum(65535)
        .describe("TCP port of the page and the WebSocket (0: a free one)");
    s.param("image_width", &O::image_width).minimum(64).maximum(640).describe("width of the camera images sent, px");
    s.param("image_fps", &O::image_fps)
        .exclusive_minimum(0)
        .maximum(30)
        .describe("images per second and camera until a client sets its own (setParameters image_fps)");
    s.param("jpeg_quality", &O::jpeg_quality).minimum(10).maximum(100).describe("JPEG quality of the images");
    s.param("depth_min_m", &O::depth_min_m).minimum(0).describe("depth at the cold end of the depth tile's colours, m");
    s.param("depth_max_m", &O::depth_max_m).exclusive_minimum(0).describe("depth at the hot end, m");
    s.param("stats_period_s", &O::stats_period_s).minimum(0.05).describe("period of the /stats channel, s");
    s.param("max_clients", &O::max_clients).minimum(1).maximum(1000).describe("WebSocket clients at once");
    s.param("queue_ticks", &O::queue_ticks)
        .minimum(1)
        .maximum(1024)
        .describe("ticks waiting for the server thread (the oldest is dropped beyond)");
    s.param("linger_s", &O::linger_s).minimum(0).describe("keep serving this long after the run's last tick, s");
    s.param("url_file", &O::url_file).describe("write the page's URL to this file (relative to the output folder)");
    s.rule("/depth_max_m", "depth_min_m < depth_max_m", [](const O& o) { return o.depth_min_m < o.depth_max_m; });
    s.stateful();
  }

  void configure(const ViewOptions& o, const StageContext& ctx) override {
    o_ = o;
    node_ = ctx.node_id;
    stop_ = ctx.stop;
    rig_ = ctx.rig;
    const std::size_t n = rig_->cameras.size();
    want_ = std::make_unique<std::atomic<bool>[]>(n);
    for (std::size_t c = 0; c < n; ++c) want_[c] = false;

    ServerOptions so;
    so.address = o.address;
    so.port = static_cast<unsigned short>(o.port);
    so.name = fmt::format("rgbdflow view ({})", rig_->name.empty() ? "no rig" : rig_->name);
    so.max_clients = static_cast<std::size_t>(o.max_clients);
    so.default_image_fps = o.image_fps;
    so.files = web_files();
    try {
      server_ = std::make_unique<FoxgloveServer>(so);
    } catch (const std::exception& e) {
      throw InputError("", "", fmt::format("view.server (node '{}'): {}", node_, e.what()));
    }
    add_channels();
    server_->on_tick(std::chrono::milliseconds(20), [this] { pump(); });
    server_->on_subscribe([this](std::uint32_t channel, std::uint64_t client) {
      if (channel == ch_rig_) server_->send_to(client, ch_rig_, stamp_ns(last_stamp_), rig_payload_);
      if (channel == ch_stats_ && last_stats_) server_->send_to(client, ch_stats_, stamp_ns(last_stamp_), last_stats_);
    });
    server_->start();
    const std::string host = o.address == "0.0.0.0" ? "127.0.0.1" : o.address;
    url_ = fmt::format("http://{}:{}/", host.find(':') != std::string::npos ? "[" + host + "]" : host, server_->port());
    std::fprintf(stderr, "view: %s  (Foxglove WebSocket: ws://%s:%u)\n", url_.c_str(),
                 host.find(':') != std::string::npos ? ("[" + host + "]").c_str() : host.c_str(), server_->port());
    std::fflush(stderr);
    if (!o.url_file.empty()) write_file_atomically(ctx.output_path(o.url_file), url_ + "\n");
  }

  void process(StageIO& io) override {
    running_.store(true, std::memory_order_relaxed);
    auto r = std::make_unique<TickRecord>();
    r->tick = io.tick();
    r->fused = io.get(fused_);
    r->truth = io.get(truth_);
    const std::size_t n = rig_->cameras.size();
    r->estimates.resize(n);
    r->poses.resize(n);
    r->depth.resize(n);
    for (std::size_t c = 0; c < n; ++c) {
      r->estimates[c] = io.get(estimates_, c);
      r->poses[c] = io.get(poses_, c);
      if (want_[c].load(std::memory_order_relaxed) && want_[c].exchange(false)) r->depth[c] = io.get(depth_, c);
    }
    r->stamp = r->fused ? r->fused->stamp : 0.0;
    for (std::size_t c = 0; c < n && !r->fused; ++c)
      if (r->estimates[c]) r->stamp = r->estimates[c]->stamp;
    std::unique_ptr<TickRecord> dropped;
    {
      std::lock_guard lock(mutex_);
      queue_.push_back(std::move(r));
      if (queue_.size() > static_cast<std::size_t>(o_.queue_ticks)) {
        dropped = std::move(queue_.front());  // released outside the lock
        queue_.pop_front();
        ++dropped_ticks_;
      }
    }
  }

  void finish() override {
    if (!server_) return;
    if (o_.linger_s > 0) {
      std::fprintf(stderr, "view: the run has ended; serving %s for %.0f s more\n", url_.c_str(), o_.linger_s);
      // Ends early on a stop request (Ctrl-C, SIGTERM), like every wait of a stage.
      const auto due =
          std::chrono::steady_clock::now() +
          std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(o_.linger_s));
      while (!(stop_ && stop_->load()) && std::chrono::steady_clock::now() < due)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    shutdown("run finished");
  }

 private:
  const std::atomic<bool>* stop_ = nullptr;  // the run's stop request (StageContext::stop)
  void shutdown(const std::string& reason) {
    if (!server_) return;
    server_->stop(reason);  // joins the server thread: no statistics call after this
    running_ = false;
    const ServerCounters k = server_->counters();
    spdlog::info("{}: {} connections, {} rejected, {} closed for bad input, {} stalled; {} messages sent, {} dropped",
                 node_, k.connections, k.rejected, k.closed_bad_input, k.closed_stalled, k.messages_sent,
                 k.messages_dropped);
    server_.reset();
    std::lock_guard lock(mutex_);
    queue_.clear();
  }

  void add_channels() {
    ch_fused_ = server_->add_channel(
        {"/fused", "rgbdflow.FusedEstimate",
         schema_of("rgbdflow.FusedEstimate",
                   {{"timestamp", kTime},
                    {"frame_id", {{"type", "string"}}},
                    {"tick", {{"type", "integer"}}},
                    {"stamp", {{"type", "number"}}},
                    {"valid", {{"type", "boolean"}}},
                    {"status", {{"type", "string"}, {"enum", {"measured", "coasting", "lost"}}}},
                    {"coast_s", {{"type", "number"}}},
                    {"pose", kPose},
                    {"position_covariance", kMat3},
                    {"cameras_used", {{"type", "integer"}}},
                    {"weights", {{"type", "object"}, {"additionalProperties", {{"type", "number"}}}}}})});
    ch_fused_pose_ =
        server_->add_channel({"/fused/pose", "foxglove.PoseInFrame",
                              schema_of("foxglove.PoseInFrame",
                                        {{"timestamp", kTime}, {"frame_id", {{"type", "string"}}}, {"pose", kPose}})});
    ch_truth_ =
        server_->add_channel({"/truth", "rgbdflow.GroundTruth",
                              schema_of("rgbdflow.GroundTruth",
                                        {{"timestamp", kTime},
                                         {"frame_id", {{"type", "string"}}},
                                         {"tick", {{"type", "integer"}}},
                                         {"valid", {{"type", "boolean"}}},
                                         {"pose", kPose},
                                         {"velocity", kVec3},
                                         {"yaw", {{"type", "number"}}},
                                         {"markers", {{"type", "array"}, {"items", kVec3}}},
                                         {"visible_cameras", {{"type", "array"}, {"items", {{"type", "string"}}}}}})});
    const json cam = {{"type", "object"},
                      {"properties",
                       {{"id", {{"type", "string"}}},
                        {"index", {{"type", "integer"}}},
                        {"pose", kPose},
                        {"forward", kVec3},
                        {"right", kVec3},
                        {"down", kVec3},
                        {"fov_h_deg", {{"type", "number"}}},
                        {"fov_v_deg", {{"type", "number"}}},
                        {"width", {{"type", "integer"}}},
                        {"height", {{"type", "integer"}}}}}};
    ch_rig_ = server_->add_channel({"/rig", "rgbdflow.Rig",
                                    schema_of("rgbdflow.Rig", {{"timestamp", kTime},
                                                               {"frame_id", {{"type", "string"}}},
                                                               {"name", {{"type", "string"}}},
                                                               {"room_size", kVec3},
                                                               {"cameras", {{"type", "array"}, {"items", cam}}}})});
    const json node = {{"type", "object"},
                       {"properties",
                        {{"id", {{"type", "string"}}},
                         {"stage", {{"type", "string"}}},
                         {"count", {{"type", "integer"}}},
                         {"rate_hz", {{"type", "number"}}},
                         {"p50_ms", {{"type", "number"}}},
                         {"p99_ms", {{"type", "number"}}},
                         {"drops", {{"type", "integer"}}},
                         {"skipped", {{"type", "integer"}}}}}};
    ch_stats_ =
        server_->add_channel({"/stats", "rgbdflow.StageStatistics",
                              schema_of("rgbdflow.StageStatistics", {{"timestamp", kTime},
                                                                     {"ticks", {{"type", "integer"}}},
                                                                     {"seconds", {{"type", "number"}}},
                                                                     {"ticks_per_second", {{"type", "number"}}},
                                                                     {"rate_hz", {{"type", "number"}}},
                                                                     {"tick_latency_p50_ms", {{"type", "number"}}},
                                                                     {"tick_latency_p99_ms", {{"type", "number"}}},
                                                                     {"nodes", {{"type", "array"}, {"items", node}}},
                                                                     {"view", {{"type", "object"}}}})});
    const std::string est_schema = schema_of("rgbdflow.CameraEstimate", {{"timestamp", kTime},
                                                                         {"frame_id", {{"type", "string"}}},
                                                                         {"camera", {{"type", "string"}}},
                                                                         {"tick", {{"type", "integer"}}},
                                                                         {"valid", {{"type", "boolean"}}},
                                                                         {"measured", {{"type", "boolean"}}},
                                                                         {"position", kVec3},
                                                                         {"velocity", kVec3},
                                                                         {"position_covariance", kMat3},
                                                                         {"measurement", kVec3},
                                                                         {"distance", {{"type", "number"}}},
                                                                         {"markers_found", {{"type", "integer"}}},
                                                                         {"pose_valid", {{"type", "boolean"}}}});
    const std::string image_schema =
        schema_of("foxglove.CompressedImage", {{"timestamp", kTime},
                                               {"frame_id", {{"type", "string"}}},
                                               {"data", {{"type", "string"}, {"contentEncoding", "base64"}}},
                                               {"format", {{"type", "string"}}}});
    for (const CameraSpec& c : rig_->cameras) {
      ch_est_.push_back(
          server_->add_channel({"/cameras/" + c.id + "/estimate", "rgbdflow.CameraEstimate", est_schema}));
      ch_image_.push_back(
          server_->add_channel({"/cameras/" + c.id + "/image", "foxglove.CompressedImage", image_schema, true}));
      ch_depth_.push_back(
          server_->add_channel({"/cameras/" + c.id + "/depth", "foxglove.CompressedImage", image_schema, true}));
    }
    json cams = json::array();
    for (std::size_t i = 0; i < rig_->cameras.size(); ++i) {
      const CameraSpec& c = rig_->cameras[i];
      const Eigen::Matrix3d& R = c.camera_to_world.R;
      const Intrinsics& in = c.ir;
      cams.push_back(
          {{"id", c.id},
           {"index", i},
           {"pose", {{"position", vec_json(c.camera_to_world.T)}, {"orientation", quat_json(Eigen::Quaterniond(R))}}},
           {"forward", vec_json(R.col(2))},
           {"right", vec_json(R.col(0))},
           {"down", vec_json(R.col(1))},
           {"fov_h_deg", in.fx > 0 ? 2.0 * std::atan(in.width / (2.0 * in.fx)) * 180.0 / std::numbers::pi : 0.0},
           {"fov_v_deg", in.fy > 0 ? 2.0 * std::atan(in.height / (2.0 * in.fy)) * 180.0 / std::numbers::pi : 0.0},
           {"width", in.width},
           {"height", in.height}});
    }
    rig_payload_ = std::make_shared<const std::string>(json{
        {"timestamp", timestamp_json(0)},
        {"frame_id", "world"},
        {"name", rig_->name},
        {"room_size", vec_json(rig_->room_size)},
        {"cameras", cams}}.dump());
  }

  static std::shared_ptr<const std::string> payload(const json& j) {
    return std::make_shared<const std::string>(j.dump());
  }

  // Server thread: every 20 ms.
  void pump() {
    std::deque<std::unique_ptr<TickRecord>> batch;
    std::uint64_t dropped = 0;
    {
      std::lock_guard lock(mutex_);
      batch.swap(queue_);
      dropped = dropped_ticks_;
    }
    for (const auto& r : batch) publish(*r);
    batch.clear();  // the messages go back to their pools before the next tick needs them
    const auto now = FoxgloveServer::Clock::now();
    for (std::size_t c = 0; c < rig_->cameras.size(); ++c)
      want_[c].store(server_->due(ch_image_[c], now) || server_->due(ch_depth_[c], now), std::memory_order_relaxed);
    if (now - last_stats_time_ >= std::chrono::duration<double>(o_.stats_period_s)) {
      last_stats_time_ = now;
      publish_stats(dropped);
    }
  }

  void publish(const TickRecord& r) {
    last_stamp_ = r.stamp;
    const std::uint64_t ts = stamp_ns(r.stamp);
    const json time = timestamp_json(r.stamp);
    if (r.fused) {
      const FusedEstimate& f = *r.fused;
      const json pose = {{"position", vec_json(f.position)}, {"orientation", quat_json(f.orientation)}};
      if (server_->has_subscribers(ch_fused_)) {
        json w = json::object();
        for (std::size_t i = 0; i < rig_->cameras.size(); ++i)
          w[rig_->cameras[i].id] = i < f.weights.size() ? f.weights[i] : 0.0;
        server_->publish(ch_fused_, ts,
                         payload({{"timestamp", time},
                                  {"frame_id", "world"},
                                  {"tick", r.tick},
                                  {"stamp", f.stamp},
                                  {"valid", f.valid},
                                  {"status", to_string(f.status)},
                                  {"coast_s", f.coast_s},
                                  {"pose", pose},
                                  {"position_covariance", mat3_json(f.P)},
                                  {"cameras_used", f.cameras_used},
                                  {"weights", w}}));
      }
      if (f.valid && server_->has_subscribers(ch_fused_pose_))
        server_->publish(ch_fused_pose_, ts, payload({{"timestamp", time}, {"frame_id", "world"}, {"pose", pose}}));
    }
    const std::shared_ptr<const GroundTruth> truth = r.truth ? r.truth : (r.fused ? r.fused->truth : nullptr);
    if (truth && server_->has_subscribers(ch_truth_)) {
      const GroundTruth& t = *truth;
      json visible = json::array();
      for (std::size_t i = 0; i < rig_->cameras.size() && i < 64; ++i)
        if (t.visible_mask & (std::uint64_t{1} << i)) visible.push_back(rig_->cameras[i].id);
      json markers = json::array();
      for (const auto& m : t.markers) markers.push_back(vec_json(m));
      server_->publish(
          ch_truth_, ts,
          payload({{"timestamp", time},
                   {"frame_id", "world"},
                   {"tick", r.tick},
                   {"valid", t.valid},
                   {"pose", {{"position", vec_json(t.position)}, {"orientation", quat_json(t.orientation)}}},
                   {"velocity", vec_json(t.velocity)},
                   {"yaw", t.yaw},
                   {"markers", markers},
                   {"visible_cameras", visible}}));
    }
    for (std::size_t c = 0; c < rig_->cameras.size(); ++c) {
      const CameraSpec& cam = rig_->cameras[c];
      const auto& e = r.estimates[c];
      const auto& p = r.poses[c];
      if ((e || p) && server_->has_subscribers(ch_est_[c])) {
        const RigidTransform& X = cam.camera_to_world;
        json j = {{"timestamp", time}, {"frame_id", "world"}, {"camera", cam.id}, {"tick", r.tick}};
        j["valid"] = e && e->valid;
        j["measured"] = e && e->measured;
        if (e && e->valid) {
          const Eigen::Vector3d pos = e->x.head<3>(), vel = e->x.tail<3>();
          j["position"] = vec_json(X.apply(pos));
          j["velocity"] = vec_json(X.R * vel);
          j["position_covariance"] = mat3_json(X.R * e->P.topLeftCorner<3, 3>() * X.R.transpose());
          j["distance"] = e->distance;
          if (e->measured) j["measurement"] = vec_json(X.apply(e->measurement));
        }
        int found = 0;
        if (p)
          for (const Marker& m : p->markers) found += m.valid ? 1 : 0;
        j["markers_found"] = found;
        j["pose_valid"] = p && p->valid;
        server_->publish(ch_est_[c], ts, payload(j));
      }
      if (const auto& d = r.depth[c]) publish_images(c, *d, p.get(), time, ts);
    }
  }

  void publish_images(std::size_t c, const DepthFrame& d, const PoseMeasurement* pose, const json& time,
                      std::uint64_t ts) {
    const auto now = FoxgloveServer::Clock::now();
    const CameraSpec& cam = rig_->cameras[c];
    const int w = o_.image_width;
    const int src_w = !d.depth.empty() ? d.depth.cols : cam.ir.width;
    const int src_h = !d.depth.empty() ? d.depth.rows : cam.ir.height;
    const int h = std::max(1, static_cast<int>(std::lround(static_cast<double>(w) * src_h / std::max(1, src_w))));
    const double s = static_cast<double>(w) / std::max(1, src_w);
    auto send = [&](std::uint32_t channel, const cv::Mat& img) {
      if (!cv::imencode(".jpg", img, jpeg_, {cv::IMWRITE_JPEG_QUALITY, o_.jpeg_quality})) return;
      // The base64 text needs no JSON escaping: it is spliced in rather than dumped through the
      // JSON writer, which would escape its tens of kilobytes character by character.
      std::string head = json{{"timestamp", time}, {"frame_id", cam.id}, {"format", "jpeg"}}.dump();
      head.pop_back();  // the closing brace
      auto text = std::make_shared<std::string>();
      text->reserve(head.size() + 12 + (jpeg_.size() + 2) / 3 * 4);
      *text += head;
      *text += ",\"data\":\"";
      base64_append(jpeg_.data(), jpeg_.size(), *text);
      *text += "\"}";
      server_->publish(channel, ts, std::move(text));
    };
    auto blank = [&](const char* what) {
      cv::Mat img(h, w, CV_8UC3, cv::Scalar(40, 40, 40));
      cv::putText(img, what, {8, h / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(200, 200, 200), 1, cv::LINE_AA);
      return img;
    };
    if (server_->due(ch_image_[c], now)) {
      cv::Mat img;
      if (d.valid && !d.bgr.empty()) {
        cv::resize(d.bgr, img, cv::Size(w, h), 0, 0, cv::INTER_AREA);
      } else if (d.valid && d.regions && !d.depth.empty()) {
        // On demand: registered at every step-th pixel only (a tile needs no more), not whole.
        d.regions->colour_subsampled(d.depth, std::max(1, src_w / w), sampled_);
        if (sampled_.cols == w && sampled_.rows == h)
          img = sampled_;
        else
          cv::resize(sampled_, img, cv::Size(w, h), 0, 0, cv::INTER_AREA);
      }
      if (!img.empty()) {
        if (pose) {
          std::vector<cv::Point> pts;
          for (std::size_t i = 0; i < pose->markers.size(); ++i) {
            const Marker& m = pose->markers[i];
            if (!m.valid) continue;
            const cv::Point pt(static_cast<int>(std::lround(m.centroid.x() * s)),
                               static_cast<int>(std::lround(m.centroid.y() * s)));
            pts.push_back(pt);
            const bool front = pose->valid && i == 0;
            cv::circle(img, pt, std::max(4, w / 50), front ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 255, 0), 2,
                       cv::LINE_AA);
          }
          if (pose->valid && pts.size() == 3) cv::polylines(img, pts, true, cv::Scalar(255, 0, 255), 1, cv::LINE_AA);
        }
      } else {
        img = blank(d.valid ? "no colour" : "no frame");
      }
      send(ch_image_[c], img);
    }
    if (server_->due(ch_depth_[c], now)) {
      cv::Mat img;
      if (d.valid && !d.depth.empty()) {
        cv::Mat small, valid, scaled;
        cv::resize(d.depth, small, cv::Size(w, h), 0, 0, cv::INTER_NEAREST);
        const double lo = o_.depth_min_m, hi = o_.depth_max_m;
        small.convertTo(scaled, CV_8U, 255.0 / (hi - lo), -255.0 * lo / (hi - lo));
        cv::applyColorMap(scaled, img, cv::COLORMAP_TURBO);
        cv::compare(small, 0.0, valid, cv::CMP_LE);
        img.setTo(cv::Scalar(0, 0, 0), valid);
      } else {
        img = blank(d.valid ? "no depth" : "no frame");
      }
      send(ch_depth_[c], img);
    }
  }

  void publish_stats(std::uint64_t dropped_ticks) {
    if (!running_.load()) return;
    const std::optional<json> stats = run_statistics_of(*this);
    if (!stats) return;
    const json& s = *stats;
    const auto now = FoxgloveServer::Clock::now();
    const double dt = prev_stats_.is_null() ? 0.0 : std::chrono::duration<double>(now - prev_time_).count();
    json nodes = json::array();
    for (const auto& [id, n] : s["nodes"].items()) {
      double rate = 0.0;
      if (dt > 0 && prev_stats_["nodes"].contains(id))
        rate = static_cast<double>(n["count"].get<std::uint64_t>() -
                                   prev_stats_["nodes"][id]["count"].get<std::uint64_t>()) /
               dt;
      nodes.push_back({{"id", id},
                       {"stage", n["stage"]},
                       {"count", n["count"]},
                       {"rate_hz", rate},
                       {"p50_ms", n["p50_ms"]},
                       {"p99_ms", n["p99_ms"]},
                       {"drops", n["drops"]},
                       {"skipped", n["skipped"]}});
    }
    const double tick_rate =
        dt > 0 ? static_cast<double>(s["ticks"].get<std::uint64_t>() - prev_stats_["ticks"].get<std::uint64_t>()) / dt
               : 0.0;
    const ServerCounters k = server_->counters();
    json j = {{"timestamp", timestamp_json(last_stamp_)},
              {"ticks", s["ticks"]},
              {"seconds", s["seconds"]},
              {"ticks_per_second", s["ticks_per_second"]},
              {"rate_hz", tick_rate},
              {"tick_latency_p50_ms", s["tick_latency_p50_ms"]},
              {"tick_latency_p99_ms", s["tick_latency_p99_ms"]},
              {"nodes", nodes},
              {"view",
               {{"clients", server_->client_count()},
                {"dropped_ticks", dropped_ticks},
                {"messages_sent", k.messages_sent},
                {"messages_dropped", k.messages_dropped}}}};
    prev_stats_ = s;
    prev_time_ = now;
    last_stats_ = payload(j);
    server_->publish(ch_stats_, stamp_ns(last_stamp_), last_stats_);
  }

  PerCameraInput<TrackEstimate> estimates_;
  PerCameraInput<PoseMeasurement> poses_;
  PerCameraInput<DepthFrame> depth_;
  Input<FusedEstimate> fused_;
  Input<GroundTruth> truth_;

  ViewOptions o_;
  std::string node_, url_;
  std::shared_ptr<const Rig> rig_;
  std::unique_ptr<FoxgloveServer> server_;
  std::unique_ptr<std::atomic<bool>[]> want_;
  std::atomic<bool> running_{false};

  std::mutex mutex_;
  std::deque<std::unique_ptr<TickRecord>> queue_;
  std::uint64_t dropped_ticks_ = 0;

  // Server thread only.
  std::uint32_t ch_fused_ = 0, ch_fused_pose_ = 0, ch_truth_ = 0, ch_rig_ = 0, ch_stats_ = 0;
  std::vector<std::uint32_t> ch_est_, ch_image_, ch_depth_;
  std::shared_ptr<const std::string> rig_payload_, last_stats_;
  double last_stamp_ = 0.0;
  std::vector<unsigned char> jpeg_;  // kept between images: no allocation per image
  cv::Mat sampled_;
  FoxgloveServer::Clock::time_point last_stats_time_{}, prev_time_{};
  json prev_stats_;
};

RGBDFLOW_REGISTER_STAGE(ViewStage);

}  // namespace rgbdflow::view
