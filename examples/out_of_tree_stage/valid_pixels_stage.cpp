// example.valid_pixels: counts the pixels with a depth reading in each frame of one camera and
// writes them as CSV (tick, stamp, valid_pixels, fraction).
// Inputs:  frame  RgbdFrame   one camera's capture
// Outputs: (none; a sink)
// Params:  path   string, default "valid_pixels_${camera}.csv"   relative to the output folder
// Example: {"id": "count_${camera}", "stage": "example.valid_pixels"}
#include <rgbdflow/messages.hpp>
#include <rgbdflow/plugin.hpp>

#include <opencv2/core.hpp>

#include <fstream>

namespace {

class ValidPixelsStage final : public rgbdflow::Stage {
 public:
  static rgbdflow::StageInfo info() {
    return rgbdflow::StageInfo("example.valid_pixels", "writes the number of valid depth pixels per frame as CSV")
        .input<rgbdflow::RgbdFrame>("frame", "one camera's capture")
        .param("path", rgbdflow::Param::string("valid_pixels_${camera}.csv").describe("CSV file, relative to the output folder"))
        .stateful();  // writes a file in tick order
  }

  void configure(const nlohmann::json& params, const rgbdflow::StageContext& ctx) override {
    out_.open(ctx.output_dir / params["path"].get<std::string>());
    if (!out_) throw std::invalid_argument("cannot write " + params["path"].get<std::string>());
    out_ << "tick,stamp,valid_pixels,fraction\n";
  }

  void process(rgbdflow::StageIO& io) override {
    const auto frame = io.input<rgbdflow::RgbdFrame>(0);
    if (!frame->delivered) return;  // this camera had no frame this tick
    // Kinect raw disparity: 2047 means no reading; depth in metric units: 0 means none.
    const int valid = frame->depth_kind == rgbdflow::RgbdFrame::DepthKind::kRawDisparity
                          ? cv::countNonZero(frame->depth < 2047)
                          : cv::countNonZero(frame->depth > 0);
    out_ << frame->tick << ',' << frame->stamp << ',' << valid << ','
         << static_cast<double>(valid) / static_cast<double>(frame->depth.total()) << '\n';
  }

  void finish() override { out_.flush(); }

 private:
  std::ofstream out_;
};
RGBDFLOW_REGISTER_STAGE(ValidPixelsStage);

}  // namespace
