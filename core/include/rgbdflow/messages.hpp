// rgbdflow/messages.hpp: the message types of the tracking pipeline (docs/architecture.md "Data model").
//
// Port type names are the kTypeName strings. Units: metres, seconds, radians; camera-frame
// quantities are in the IR (depth) camera's OpenCV frame unless said otherwise; world quantities
// in the room frame (z up). Every per-camera chain emits exactly one message per tick: when a
// camera saw nothing, its messages say so (`valid = false`) instead of being absent, so joins by
// tick never starve.
#pragma once

#include <rgbdflow/message.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <array>
#include <memory>
#include <vector>

namespace rgbdflow {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// What the simulator or a recording knows of the truth at one tick (world frame).
struct RGBDFLOW_API GroundTruth final : MessageOf<GroundTruth> {
  static constexpr const char* kTypeName = "GroundTruth";
  bool valid = false;                                  // false when the source has no truth
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // centre of the marker triangle
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // robot body -> world
  double yaw = 0.0;
  // [0] is the front marker; zero when the source knows no markers (a TUM sequence). Eigen
  // vectors are not zeroed by {}: each is initialised explicitly.
  std::array<Eigen::Vector3d, 3> markers{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::uint64_t visible_mask = 0;  // bit c: camera c sees all three markers (simulator)

  void write_payload(BinaryWriter& w) const override;
  static std::shared_ptr<Message> read_payload(BinaryReader& r);
  nlohmann::json fields() const override;
};

// One camera's capture at one tick.
struct RGBDFLOW_API RgbdFrame final : MessageOf<RgbdFrame> {
  static constexpr const char* kTypeName = "RgbdFrame";
  enum class DepthKind : std::uint8_t {
    kRawDisparity = 0,    // Kinect v1 11-bit raw disparity, CV_16UC1, 2047 = none
    kMillimetreLike = 1,  // CV_16UC1 depth in units of 1/depth_scale metres (TUM: 5000/m), 0 = none
  };
  bool delivered = false;  // false: the camera produced no frame this tick (dropout, lag)
  DepthKind depth_kind = DepthKind::kRawDisparity;
  double depth_scale = 0.0;                  // units per metre for kMillimetreLike
  bool registered = false;                   // depth already on the colour camera's grid (TUM)
  cv::Mat depth;                             // CV_16UC1, on the IR grid unless `registered`
  cv::Mat bgr;                               // CV_8UC3 on the RGB camera's grid
  std::shared_ptr<const GroundTruth> truth;  // may be null

  void write_payload(BinaryWriter& w) const override;
  static std::shared_ptr<Message> read_payload(BinaryReader& r);
  nlohmann::json fields() const override;
};

// A DepthFrame's registered colour and xyz computed on demand, region by region: the lazily
// evaluated view a producer attaches instead of the full-frame images when every consumer of its
// output reads regions only (PortSpec::reads_regions; docs/architecture.md "Demand-driven work").
// Every call writes exactly the values the full-frame images would hold at those pixels. The
// implementation lives in the producer's plugin (depth.pipeline), which stays loaded while its
// stage exists; do not keep such a frame past the run.
class RGBDFLOW_API DepthRegions {
 public:
  virtual ~DepthRegions();
  // The pixels of `roi` (clipped to the frame) of the registered colour (CV_8UC3) or of xyz
  // (CV_32FC3), written into out(roi). `out` is (re)allocated at the frame's size when its size
  // or type differs; its pixels outside roi are left as they were. depth: the frame's depth.
  virtual void colour(const cv::Mat& depth, cv::Rect roi, cv::Mat& out) const = 0;
  virtual void xyz(const cv::Mat& depth, cv::Rect roi, cv::Mat& out) const = 0;
  // The registered colour at the pixels (step u', step v') of the frame, as an image of
  // ceil(w / step) x ceil(h / step) pixels: out(v', u') = colour(step v', step u').
  virtual void colour_subsampled(const cv::Mat& depth, int step, cv::Mat& out) const = 0;
};

// Depth after validity, correction and temporal filtering, with its 3D points and the colour
// registered at each depth pixel.
struct RGBDFLOW_API DepthFrame final : MessageOf<DepthFrame> {
  static constexpr const char* kTypeName = "DepthFrame";
  bool valid = false;  // false when the camera delivered nothing
  cv::Mat depth;       // CV_32FC1 metres, 0 = invalid
  cv::Mat xyz;         // CV_32FC3 camera-frame points (empty when not produced)
  cv::Mat bgr;         // CV_8UC3 colour at each depth pixel (empty when not produced)
  // Set instead of bgr and xyz when every consumer reads regions only: they are then computed
  // on demand, per region (null otherwise).
  std::shared_ptr<const DepthRegions> regions;
  std::shared_ptr<const GroundTruth> truth;

  // The full-frame images whether produced or on demand (computed whole from `regions` when
  // the producer left them out; empty when neither).
  cv::Mat colour_image() const;
  cv::Mat xyz_image() const;

  void write_payload(BinaryWriter& w) const override;
  static std::shared_ptr<Message> read_payload(BinaryReader& r);
  nlohmann::json fields() const override;
};

struct Marker {
  bool valid = false;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();  // pixel, depth grid (paper eq. 15)
  double area = 0.0;                                   // pixels (m00)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();     // camera frame, metres
  double hole_fraction = 0.0;  // share of the blob's pixels without depth (0..1), its point made without them
};

// The robot pose measured by one camera from its markers (camera frame).
struct RGBDFLOW_API PoseMeasurement final : MessageOf<PoseMeasurement> {
  static constexpr const char* kTypeName = "PoseMeasurement";
  bool valid = false;  // false: "no measurement" this tick (fewer than three markers, ...)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // triangle centre
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // columns: heading, left, up axes
  std::vector<Marker> markers;                             // [0] front when valid
  std::shared_ptr<const GroundTruth> truth;

  // The markers' mean share of pixels without depth (0 without markers).
  double hole_fraction() const {
    double h = 0.0;
    for (const Marker& m : markers) h += m.hole_fraction;
    return markers.empty() ? 0.0 : h / static_cast<double>(markers.size());
  }

  void write_payload(BinaryWriter& w) const override;
  static std::shared_ptr<Message> read_payload(BinaryReader& r);
  nlohmann::json fields() const override;
};

// One camera's filtered track (camera frame).
struct RGBDFLOW_API TrackEstimate final : MessageOf<TrackEstimate> {
  static constexpr const char* kTypeName = "TrackEstimate";
  bool valid = false;             // an estimate exists (the filter is initialised and healthy)
  bool measured = false;          // a measurement was used this tick (else prediction only)
  Vector6d x = Vector6d::Zero();  // [x y z vx vy vz]
  Matrix6d P = Matrix6d::Identity();
  Eigen::Vector3d measurement = Eigen::Vector3d::Zero();   // the raw position when measured
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // last measured orientation
  double distance = 0.0;                                   // |position|: distance from the camera, m (Z_n)
  Eigen::Matrix3d K = Eigen::Matrix3d::Zero();             // the camera's residual covariance K_n
  // The share of P's position block that comes from the measurement noise, in [0, 1]: that part
  // of the error is the camera's own (independent of the other cameras'); the rest comes from
  // the motion model, which every camera's filter follows alike, so fusion treats it as shared.
  // 1 (the default): all of it is the camera's own.
  double measurement_share = 1.0;
  std::shared_ptr<const GroundTruth> truth;

  void write_payload(BinaryWriter& w) const override;
  static std::shared_ptr<Message> read_payload(BinaryReader& r);
  nlohmann::json fields() const override;
};

// What the tracker reports at a tick.
enum class TrackStatus : std::uint8_t {
  kLost = 0,      // nothing reported: no camera has a track, or the coast bound was passed
  kMeasured = 1,  // at least one fused camera measured the robot this tick
  kCoasting = 2,  // predicted only (no camera measured); coast_s says for how long
};
RGBDFLOW_API const char* to_string(TrackStatus s);  // "lost", "measured", "coasting"

// The fused estimate of all cameras (world frame).
struct RGBDFLOW_API FusedEstimate final : MessageOf<FusedEstimate> {
  static constexpr const char* kTypeName = "FusedEstimate";
  bool valid = false;  // the tracker reports this tick (status measured or coasting)
  TrackStatus status = TrackStatus::kLost;
  double coast_s = 0.0;  // s since a camera last measured the robot (0 when measured)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  std::vector<double> weights;  // one per camera of the rig, 0 for excluded cameras
  int cameras_used = 0;
  std::shared_ptr<const GroundTruth> truth;

  void write_payload(BinaryWriter& w) const override;
  static std::shared_ptr<Message> read_payload(BinaryReader& r);
  nlohmann::json fields() const override;
};

// A new message of type Out made from `in`, the message it is computed from: the stamp and the
// ground truth are carried over (a default Out when `in` is null). For stages that turn one
// message into another, e.g. derived_message<DepthFrame>(io.input<RgbdFrame>(0)).
template <typename Out, typename In>
std::shared_ptr<Out> derived_message(const std::shared_ptr<const In>& in) {
  auto out = std::make_shared<Out>();
  if (in) {
    out->stamp = in->stamp;
    out->truth = in->truth;
  }
  return out;
}

}  // namespace rgbdflow
