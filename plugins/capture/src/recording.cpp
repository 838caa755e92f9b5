#include <rgbdflow/capture/recording.hpp>
#include <rgbdflow/error.hpp>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include <charconv>
#include <sstream>

namespace rgbdflow::capture {

namespace fs = std::filesystem;

namespace {

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    out.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (!out.empty() && !out.back().empty() && out.back().back() == '\r') out.back().pop_back();
  return out;
}

// Exact parse of a %.17g number (std::from_chars round-trips).
bool parse_double(const std::string& s, double& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}
bool parse_u64(const std::string& s, std::uint64_t& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::string g17(double v) { return fmt::format("{:.17g}", v); }

}  // namespace

cv::Mat read_image_checked(const fs::path& file, int expected_type, int width, int height, const std::string& what) {
  if (!fs::exists(file)) throw CorruptFrame(fmt::format("{}: file missing: {}", what, file.string()));
  cv::Mat m;
  try {
    m = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw CorruptFrame(fmt::format("{}: cannot decode {} ({})", what, file.string(), e.what()));
  }
  if (m.empty())
    throw CorruptFrame(fmt::format("{}: cannot decode {} (truncated or not an image)", what, file.string()));
  if (m.type() != expected_type)
    throw CorruptFrame(fmt::format("{}: {} has pixel type {}, expected {}", what, file.string(),
                                   cv::typeToString(m.type()), cv::typeToString(expected_type)));
  if ((width > 0 && m.cols != width) || (height > 0 && m.rows != height))
    throw CorruptFrame(
        fmt::format("{}: {} is {}x{}, expected {}x{}", what, file.string(), m.cols, m.rows, width, height));
  return m;
}

const std::vector<std::string>& truth_columns() {
  static const std::vector<std::string> cols = {"valid", "x",    "y",    "z",    "vx",   "vy",          "vz",   "qw",
                                                "qx",    "qy",   "qz",   "yaw",  "m0_x", "m0_y",        "m0_z", "m1_x",
                                                "m1_y",  "m1_z", "m2_x", "m2_y", "m2_z", "visible_mask"};
  return cols;
}

std::string truth_row(std::uint64_t tick, double stamp, const GroundTruth& gt) {
  std::string s = fmt::format("{},{},{}", tick, g17(stamp), gt.valid ? 1 : 0);
  auto add = [&](double v) {
    s += ',';
    s += g17(v);
  };
  for (int i = 0; i < 3; ++i) add(gt.position[i]);
  for (int i = 0; i < 3; ++i) add(gt.velocity[i]);
  add(gt.orientation.w());
  add(gt.orientation.x());
  add(gt.orientation.y());
  add(gt.orientation.z());
  add(gt.yaw);
  for (const auto& m : gt.markers)
    for (int i = 0; i < 3; ++i) add(m[i]);
  s += fmt::format(",{}", gt.visible_mask);
  return s;
}

// ---------------------------------------------------------------------------------------------
// Writer

RecordingWriter::RecordingWriter(fs::path folder, const Rig& rig, int png_compression) : folder_(std::move(folder)) {
  if (fs::exists(folder_ / "frames.csv"))
    throw std::invalid_argument(
        fmt::format("{} already holds a recording (frames.csv); choose another path", folder_.string()));
  if (rig.cameras.empty()) throw std::invalid_argument("recording needs a rig with at least one camera");
  fs::create_directories(folder_);
  nlohmann::json rig_doc = rig.raw;
  if (!rig_doc.is_object() || !rig_doc.contains("cameras"))
    throw std::invalid_argument("the rig has no JSON document to copy into rig.json (load it from a file)");
  write_file_atomically(folder_ / "rig.json", rig_doc.dump(2) + '\n');
  for (const auto& c : rig.cameras) {
    camera_ids_.push_back(c.id);
    fs::create_directories(folder_ / c.id / "depth");
    fs::create_directories(folder_ / c.id / "rgb");
  }
  png_params_ = {cv::IMWRITE_PNG_COMPRESSION, png_compression};
  frames_.emplace(folder_ / "frames.csv", /*partial=*/true);
  truth_.emplace(folder_ / "ground_truth.csv", /*partial=*/true);
  frames_->write("tick,stamp,camera,delivered,depth_file,rgb_file\n");
  std::string header = "tick,stamp";
  for (const auto& c : truth_columns()) header += ',' + c;
  truth_->write(header + '\n');
}

void RecordingWriter::write_frame(std::uint64_t tick, double stamp, int camera, const RgbdFrame& frame) {
  const std::string& id = camera_ids_.at(static_cast<std::size_t>(camera));
  std::string depth_rel, rgb_rel;
  if (frame.delivered) {
    if (frame.depth.type() != CV_16UC1)
      throw std::invalid_argument(fmt::format("camera {} tick {}: depth is not CV_16UC1", id, tick));
    depth_rel = fmt::format("{}/depth/{}.png", id, tick);
    if (!cv::imwrite((folder_ / depth_rel).string(), frame.depth, png_params_))
      throw std::runtime_error("cannot write " + (folder_ / depth_rel).string());
    if (!frame.bgr.empty()) {
      rgb_rel = fmt::format("{}/rgb/{}.png", id, tick);
      if (!cv::imwrite((folder_ / rgb_rel).string(), frame.bgr, png_params_))
        throw std::runtime_error("cannot write " + (folder_ / rgb_rel).string());
    }
  }
  std::lock_guard lock(mutex_);
  frames_->write(fmt::format("{},{},{},{},{},{}\n", tick, g17(stamp), id, frame.delivered ? 1 : 0, depth_rel, rgb_rel));
}

void RecordingWriter::write_truth(std::uint64_t tick, double stamp, const GroundTruth& gt) {
  std::lock_guard lock(mutex_);
  truth_->write(truth_row(tick, stamp, gt) + '\n');
}

void RecordingWriter::flush() {
  std::lock_guard lock(mutex_);
  // Both are closed (renamed) even when one fails.
  std::string errors;
  for (auto* f : {&frames_, &truth_}) {
    try {
      (*f)->close();
    } catch (const std::exception& e) {
      errors += (errors.empty() ? "" : "; ") + std::string(e.what());
    }
  }
  if (!errors.empty()) throw std::runtime_error(errors);
}

// ---------------------------------------------------------------------------------------------
// Reader

RecordingReader::RecordingReader(const fs::path& folder) : folder_(folder) {
  if (!fs::exists(folder_ / "rig.json"))
    throw InputError(folder_.string(), "", "not an rgbdflow recording (no rig.json)");
  rig_ = load_rig(folder_ / "rig.json");
  const fs::path frames_file = folder_ / "frames.csv";
  std::ifstream in(frames_file);
  if (!in) throw InputError(frames_file.string(), "", "cannot open (not an rgbdflow recording?)");
  std::string line;
  std::getline(in, line);
  if (split_csv(line) != std::vector<std::string>{"tick", "stamp", "camera", "delivered", "depth_file", "rgb_file"})
    throw InputError(frames_file.string(), "",
                     "line 1: expected the header tick,stamp,camera,delivered,depth_file,rgb_file");
  std::map<std::uint64_t, std::size_t> index_of;
  struct Row {
    std::uint64_t tick;
    double stamp;
    int camera;
    FrameEntry e;
  };
  std::vector<Row> rows;
  for (int lineno = 2; std::getline(in, line); ++lineno) {
    if (line.empty()) continue;
    const auto f = split_csv(line);
    auto bad = [&](const std::string& why) {
      throw InputError(frames_file.string(), "", fmt::format("line {}: {} (\"{}\")", lineno, why, line));
    };
    if (f.size() != 6) bad("expected 6 fields");
    Row r;
    if (!parse_u64(f[0], r.tick)) bad("tick is not an unsigned integer");
    if (!parse_double(f[1], r.stamp)) bad("stamp is not a number");
    r.camera = rig_.index_of(f[2]);
    if (r.camera < 0) bad(fmt::format("camera '{}' is not in rig.json", f[2]));
    if (f[3] != "0" && f[3] != "1") bad("delivered must be 0 or 1");
    r.e.delivered = f[3] == "1";
    if (r.e.delivered) {
      if (f[4].empty()) bad("a delivered frame needs a depth_file");
      r.e.depth_file = folder_ / f[4];
      if (!f[5].empty()) r.e.rgb_file = folder_ / f[5];
    }
    rows.push_back(std::move(r));
    index_of.emplace(rows.back().tick, 0);
  }
  std::size_t k = 0;
  for (auto& [tick, idx] : index_of) {
    idx = k++;
    ticks_.push_back(tick);
  }
  const std::size_t ncam = rig_.cameras.size();
  stamps_.assign(ticks_.size(), 0.0);
  frames_.assign(ticks_.size(), std::vector<FrameEntry>(ncam));
  present_.assign(ticks_.size(), std::vector<char>(ncam, 0));
  for (auto& r : rows) {
    const std::size_t i = index_of[r.tick];
    stamps_[i] = r.stamp;
    frames_[i][static_cast<std::size_t>(r.camera)] = std::move(r.e);
    present_[i][static_cast<std::size_t>(r.camera)] = 1;
  }
  // Ground truth (optional).
  truth_.assign(ticks_.size(), std::make_shared<const GroundTruth>());
  const fs::path truth_file = folder_ / "ground_truth.csv";
  std::ifstream tin(truth_file);
  if (tin) {
    std::getline(tin, line);
    for (int lineno = 2; std::getline(tin, line); ++lineno) {
      if (line.empty()) continue;
      const auto f = split_csv(line);
      auto bad = [&](const std::string& why) {
        throw InputError(truth_file.string(), "", fmt::format("line {}: {}", lineno, why));
      };
      if (f.size() != 2 + truth_columns().size()) bad(fmt::format("expected {} fields", 2 + truth_columns().size()));
      std::uint64_t tick = 0;
      if (!parse_u64(f[0], tick)) bad("tick is not an unsigned integer");
      const auto it = index_of.find(tick);
      if (it == index_of.end()) continue;  // truth of a tick without frames
      double v[22];
      for (int c = 0; c < 22; ++c)
        if (!parse_double(f[static_cast<std::size_t>(c + 1)], v[c]))
          bad(fmt::format("field {} is not a number", c + 2));
      auto gt = std::make_shared<GroundTruth>();
      gt->tick = tick;
      gt->stamp = v[0];
      gt->valid = v[1] != 0.0;
      gt->position = {v[2], v[3], v[4]};
      gt->velocity = {v[5], v[6], v[7]};
      gt->orientation = Eigen::Quaterniond(v[8], v[9], v[10], v[11]);
      gt->yaw = v[12];
      for (int m = 0; m < 3; ++m)
        gt->markers[static_cast<std::size_t>(m)] = {v[13 + 3 * m], v[14 + 3 * m], v[15 + 3 * m]};
      if (!parse_u64(f.back(), gt->visible_mask)) bad("visible_mask is not an unsigned integer");
      truth_[it->second] = std::move(gt);
    }
  }
}

const FrameEntry* RecordingReader::frame(std::size_t i, int camera) const {
  if (i >= ticks_.size() || camera < 0 || static_cast<std::size_t>(camera) >= rig_.cameras.size()) return nullptr;
  return present_[i][static_cast<std::size_t>(camera)] ? &frames_[i][static_cast<std::size_t>(camera)] : nullptr;
}

std::shared_ptr<const GroundTruth> RecordingReader::truth(std::size_t i) const { return truth_.at(i); }

void RecordingReader::load(std::size_t i, int camera, RgbdFrame& out) const {
  const FrameEntry* e = frame(i, camera);
  const CameraSpec& cam = rig_.cameras.at(static_cast<std::size_t>(camera));
  out.delivered = false;
  out.depth_kind = cam.depth_scale > 0 ? RgbdFrame::DepthKind::kMillimetreLike : RgbdFrame::DepthKind::kRawDisparity;
  out.depth_scale = cam.depth_scale;
  out.registered = cam.depth_registered;
  if (!e || !e->delivered) return;
  const std::string what = fmt::format("frame {} of camera {}", ticks_[i], cam.id);
  const Intrinsics& dk = cam.depth_grid();
  out.depth = read_image_checked(e->depth_file, CV_16UC1, dk.width, dk.height, what);
  if (!e->rgb_file.empty()) out.bgr = read_image_checked(e->rgb_file, CV_8UC3, cam.rgb.width, cam.rgb.height, what);
  out.delivered = true;
}

}  // namespace rgbdflow::capture
