#include <rgbdflow/messages.hpp>

#include <map>
#include <mutex>
#include <stdexcept>

namespace rgbdflow {

Message::~Message() = default;
nlohmann::json Message::fields() const { return nlohmann::json::object(); }

// ---------------------------------------------------------------------------------------------
// Archive primitives.

void BinaryWriter::put(const cv::Mat& m) {
  put<std::int32_t>(m.rows);
  put<std::int32_t>(m.cols);
  put<std::int32_t>(m.empty() ? -1 : m.type());
  if (m.empty()) return;
  const std::size_t row_bytes = m.cols * m.elemSize();
  for (int r = 0; r < m.rows; ++r) {
    const auto* p = m.ptr<std::uint8_t>(r);
    bytes_.insert(bytes_.end(), p, p + row_bytes);
  }
}

std::string BinaryReader::get_string() {
  const auto n = get<std::uint32_t>();
  need(n);
  std::string s(reinterpret_cast<const char*>(data_ + pos_), n);
  pos_ += n;
  return s;
}

cv::Mat BinaryReader::get_mat() {
  const auto rows = get<std::int32_t>();
  const auto cols = get<std::int32_t>();
  const auto type = get<std::int32_t>();
  if (type < 0) return {};
  if (rows < 0 || cols < 0 || rows > 1 << 16 || cols > 1 << 16) throw std::runtime_error("bad image size");
  cv::Mat m(rows, cols, type);
  const std::size_t n = m.total() * m.elemSize();
  need(n);
  std::memcpy(m.data, data_ + pos_, n);
  pos_ += n;
  return m;
}

// ---------------------------------------------------------------------------------------------
// Type registry.

namespace {
struct TypeTable {
  std::mutex mutex;
  std::map<std::string, PayloadReader, std::less<>> readers;
};
TypeTable& types() {
  static TypeTable table;
  return table;
}

template <typename T>
bool register_core_type() {
  register_message_type(T::kTypeName, &T::read_payload);
  return true;
}

[[maybe_unused]] const bool kCoreTypesRegistered =
    register_core_type<GroundTruth>() && register_core_type<RgbdFrame>() && register_core_type<DepthFrame>() &&
    register_core_type<PoseMeasurement>() && register_core_type<TrackEstimate>() && register_core_type<FusedEstimate>();

void put_truth(BinaryWriter& w, const std::shared_ptr<const GroundTruth>& t) {
  w.put<std::uint8_t>(t ? 1 : 0);
  if (t) t->write_payload(w);
}
std::shared_ptr<const GroundTruth> get_truth(BinaryReader& r) {
  if (r.get<std::uint8_t>() == 0) return nullptr;
  return std::static_pointer_cast<const GroundTruth>(GroundTruth::read_payload(r));
}
void put_vec3(BinaryWriter& w, const Eigen::Vector3d& v) { w.put_matrix(v); }
Eigen::Vector3d get_vec3(BinaryReader& r) { return r.get_matrix<Eigen::Vector3d>(); }
}  // namespace

void register_message_type(std::string type_name, PayloadReader reader) {
  auto& t = types();
  std::lock_guard lock(t.mutex);
  t.readers[std::move(type_name)] = std::move(reader);
}

void write_message(const Message& m, BinaryWriter& w) {
  w.put(std::string(m.type_name()));
  w.put<std::uint64_t>(m.tick);
  w.put<double>(m.stamp);
  w.put<std::int32_t>(m.camera);
  m.write_payload(w);
}

MessagePtr read_message(BinaryReader& r) {
  const std::string type = r.get_string();
  const auto tick = r.get<std::uint64_t>();
  const auto stamp = r.get<double>();
  const auto camera = r.get<std::int32_t>();
  PayloadReader reader;
  {
    auto& t = types();
    std::lock_guard lock(t.mutex);
    auto it = t.readers.find(type);
    if (it == t.readers.end()) throw std::runtime_error("unknown message type '" + type + "'");
    reader = it->second;
  }
  auto m = reader(r);
  m->tick = tick;
  m->stamp = stamp;
  m->camera = camera;
  return m;
}

// ---------------------------------------------------------------------------------------------
// Payloads of the core types.

void GroundTruth::write_payload(BinaryWriter& w) const {
  w.put<std::uint8_t>(valid);
  put_vec3(w, position);
  put_vec3(w, velocity);
  w.put_matrix(orientation.coeffs());
  w.put<double>(yaw);
  for (const auto& m : markers) put_vec3(w, m);
  w.put<std::uint64_t>(visible_mask);
}
std::shared_ptr<Message> GroundTruth::read_payload(BinaryReader& r) {
  auto g = std::make_shared<GroundTruth>();
  g->valid = r.get<std::uint8_t>() != 0;
  g->position = get_vec3(r);
  g->velocity = get_vec3(r);
  g->orientation.coeffs() = r.get_matrix<Eigen::Vector4d>();
  g->yaw = r.get<double>();
  for (auto& m : g->markers) m = get_vec3(r);
  g->visible_mask = r.get<std::uint64_t>();
  return g;
}

void RgbdFrame::write_payload(BinaryWriter& w) const {
  w.put<std::uint8_t>(delivered);
  w.put<std::uint8_t>(static_cast<std::uint8_t>(depth_kind));
  w.put<double>(depth_scale);
  w.put<std::uint8_t>(registered);
  w.put(depth);
  w.put(bgr);
  put_truth(w, truth);
}
std::shared_ptr<Message> RgbdFrame::read_payload(BinaryReader& r) {
  auto f = std::make_shared<RgbdFrame>();
  f->delivered = r.get<std::uint8_t>() != 0;
  f->depth_kind = static_cast<DepthKind>(r.get<std::uint8_t>());
  f->depth_scale = r.get<double>();
  f->registered = r.get<std::uint8_t>() != 0;
  f->depth = r.get_mat();
  f->bgr = r.get_mat();
  f->truth = get_truth(r);
  return f;
}

DepthRegions::~DepthRegions() = default;

cv::Mat DepthFrame::colour_image() const {
  if (!bgr.empty() || !regions || depth.empty()) return bgr;
  cv::Mat out;
  regions->colour(depth, cv::Rect(0, 0, depth.cols, depth.rows), out);
  return out;
}

cv::Mat DepthFrame::xyz_image() const {
  if (!xyz.empty() || !regions || depth.empty()) return xyz;
  cv::Mat out;
  regions->xyz(depth, cv::Rect(0, 0, depth.cols, depth.rows), out);
  return out;
}

// Images left to `regions` are written whole: a recording does not depend on who read the frame.
void DepthFrame::write_payload(BinaryWriter& w) const {
  w.put<std::uint8_t>(valid);
  w.put(depth);
  w.put(xyz_image());
  w.put(colour_image());
  put_truth(w, truth);
}
std::shared_ptr<Message> DepthFrame::read_payload(BinaryReader& r) {
  auto f = std::make_shared<DepthFrame>();
  f->valid = r.get<std::uint8_t>() != 0;
  f->depth = r.get_mat();
  f->xyz = r.get_mat();
  f->bgr = r.get_mat();
  f->truth = get_truth(r);
  return f;
}

void PoseMeasurement::write_payload(BinaryWriter& w) const {
  w.put<std::uint8_t>(valid);
  put_vec3(w, position);
  w.put_matrix(rotation);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(markers.size()));
  for (const auto& m : markers) {
    w.put<std::uint8_t>(m.valid);
    w.put_matrix(m.centroid);
    w.put<double>(m.area);
    put_vec3(w, m.point);
    w.put<double>(m.hole_fraction);
  }
  put_truth(w, truth);
}
std::shared_ptr<Message> PoseMeasurement::read_payload(BinaryReader& r) {
  auto p = std::make_shared<PoseMeasurement>();
  p->valid = r.get<std::uint8_t>() != 0;
  p->position = get_vec3(r);
  p->rotation = r.get_matrix<Eigen::Matrix3d>();
  const auto n = r.get<std::uint32_t>();
  if (n > 1024) throw std::runtime_error("bad marker count");
  p->markers.resize(n);
  for (auto& m : p->markers) {
    m.valid = r.get<std::uint8_t>() != 0;
    m.centroid = r.get_matrix<Eigen::Vector2d>();
    m.area = r.get<double>();
    m.point = get_vec3(r);
    m.hole_fraction = r.get<double>();
  }
  p->truth = get_truth(r);
  return p;
}

void TrackEstimate::write_payload(BinaryWriter& w) const {
  w.put<std::uint8_t>(valid);
  w.put<std::uint8_t>(measured);
  w.put_matrix(x);
  w.put_matrix(P);
  put_vec3(w, measurement);
  w.put_matrix(rotation);
  w.put<double>(distance);
  w.put_matrix(K);
  w.put<double>(measurement_share);
  put_truth(w, truth);
}
std::shared_ptr<Message> TrackEstimate::read_payload(BinaryReader& r) {
  auto e = std::make_shared<TrackEstimate>();
  e->valid = r.get<std::uint8_t>() != 0;
  e->measured = r.get<std::uint8_t>() != 0;
  e->x = r.get_matrix<Vector6d>();
  e->P = r.get_matrix<Matrix6d>();
  e->measurement = get_vec3(r);
  e->rotation = r.get_matrix<Eigen::Matrix3d>();
  e->distance = r.get<double>();
  e->K = r.get_matrix<Eigen::Matrix3d>();
  e->measurement_share = r.get<double>();
  e->truth = get_truth(r);
  return e;
}

const char* to_string(TrackStatus s) {
  switch (s) {
    case TrackStatus::kMeasured:
      return "measured";
    case TrackStatus::kCoasting:
      return "coasting";
    case TrackStatus::kLost:
      break;
  }
  return "lost";
}

void FusedEstimate::write_payload(BinaryWriter& w) const {
  w.put<std::uint8_t>(valid);
  w.put<std::uint8_t>(static_cast<std::uint8_t>(status));
  w.put<double>(coast_s);
  put_vec3(w, position);
  w.put_matrix(P);
  w.put_matrix(orientation.coeffs());
  w.put<std::uint32_t>(static_cast<std::uint32_t>(weights.size()));
  for (double x : weights) w.put<double>(x);
  w.put<std::int32_t>(cameras_used);
  put_truth(w, truth);
}
std::shared_ptr<Message> FusedEstimate::read_payload(BinaryReader& r) {
  auto f = std::make_shared<FusedEstimate>();
  f->valid = r.get<std::uint8_t>() != 0;
  const auto status = r.get<std::uint8_t>();
  if (status > 2) throw std::runtime_error("bad track status");
  f->status = static_cast<TrackStatus>(status);
  f->coast_s = r.get<double>();
  f->position = get_vec3(r);
  f->P = r.get_matrix<Eigen::Matrix3d>();
  f->orientation.coeffs() = r.get_matrix<Eigen::Vector4d>();
  const auto n = r.get<std::uint32_t>();
  if (n > 1024) throw std::runtime_error("bad weight count");
  f->weights.resize(n);
  for (auto& x : f->weights) x = r.get<double>();
  f->cameras_used = r.get<std::int32_t>();
  f->truth = get_truth(r);
  return f;
}

// ---------------------------------------------------------------------------------------------
// fields(): flat scalar views for CSV sinks.

namespace {
void put3(nlohmann::json& j, const std::string& prefix, const Eigen::Vector3d& v) {
  j[prefix + "x"] = v.x();
  j[prefix + "y"] = v.y();
  j[prefix + "z"] = v.z();
}
void put_truth_fields(nlohmann::json& j, const std::shared_ptr<const GroundTruth>& t) {
  j["truth_valid"] = t && t->valid;
  put3(j, "truth_", t ? t->position : Eigen::Vector3d::Zero());
}
}  // namespace

nlohmann::json GroundTruth::fields() const {
  nlohmann::json j = {{"valid", valid}, {"yaw", yaw}, {"visible_mask", visible_mask}};
  put3(j, "", position);
  put3(j, "v", velocity);
  for (int i = 0; i < 3; ++i) put3(j, "m" + std::to_string(i) + "_", markers[static_cast<std::size_t>(i)]);
  return j;
}
nlohmann::json RgbdFrame::fields() const {
  nlohmann::json j = {
      {"delivered", delivered},
      {"width", depth.cols},
      {"height", depth.rows},
      {"valid_pixels",
       depth.empty() ? 0 : cv::countNonZero(depth_kind == DepthKind::kRawDisparity ? (depth < 2047) : (depth > 0))}};
  put_truth_fields(j, truth);
  return j;
}
nlohmann::json DepthFrame::fields() const {
  nlohmann::json j = {{"valid", valid}, {"valid_pixels", depth.empty() ? 0 : cv::countNonZero(depth > 0)}};
  put_truth_fields(j, truth);
  return j;
}
nlohmann::json PoseMeasurement::fields() const {
  nlohmann::json j = {{"valid", valid}};
  put3(j, "", position);
  put3(j, "heading_", rotation.col(0));
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string k = "m" + std::to_string(i) + "_";
    const Marker m = i < markers.size() ? markers[i] : Marker{};
    j[k + "valid"] = m.valid;
    j[k + "u"] = m.centroid.x();
    j[k + "v"] = m.centroid.y();
    j[k + "area"] = m.area;
    j[k + "holes"] = m.hole_fraction;
    put3(j, k, m.point);
  }
  put_truth_fields(j, truth);
  return j;
}
nlohmann::json TrackEstimate::fields() const {
  nlohmann::json j = {{"valid", valid}, {"measured", measured}, {"distance", distance}};
  const char* names[] = {"x", "y", "z", "vx", "vy", "vz"};
  for (int i = 0; i < 6; ++i) j[names[i]] = x(i);
  for (int i = 0; i < 3; ++i) j[std::string("p_") + names[i] + names[i]] = P(i, i);
  put3(j, "meas_", measurement);
  j["k_trace"] = K.trace();
  j["measurement_share"] = measurement_share;
  put_truth_fields(j, truth);
  return j;
}
nlohmann::json FusedEstimate::fields() const {
  nlohmann::json j = {
      {"valid", valid}, {"status", to_string(status)}, {"coast_s", coast_s}, {"cameras_used", cameras_used}};
  put3(j, "", position);
  j["p_xx"] = P(0, 0);
  j["p_xy"] = P(0, 1);
  j["p_xz"] = P(0, 2);
  j["p_yy"] = P(1, 1);
  j["p_yz"] = P(1, 2);
  j["p_zz"] = P(2, 2);
  for (std::size_t i = 0; i < weights.size(); ++i) j["weight_" + std::to_string(i)] = weights[i];
  put_truth_fields(j, truth);
  return j;
}

}  // namespace rgbdflow
