#include "csv_stage.hpp"

#include <rgbdflow/plugin.hpp>

#include <fmt/format.h>

namespace rgbdflow::io {

namespace fs = std::filesystem;

void CsvStage::declare(StageSpec<CsvOptions>& s) {
  s.stage("io.csv", "writes the scalar fields of any message as CSV rows");
  s.any_input(in_, "in", "messages of any type");
  s.param("path", &CsvOptions::path).describe("CSV file, relative to the output folder");
  s.stateful();
}

void CsvStage::configure(const CsvOptions& options, const StageContext& ctx) {
  file_ = ctx.output_path(options.path);
  if (file_.has_parent_path()) fs::create_directories(file_.parent_path());
  out_.emplace(file_, /*partial=*/true);
}

namespace {
void append_value(std::string& s, const nlohmann::json& v) {
  if (v.is_boolean())
    s += v.get<bool>() ? '1' : '0';
  else if (v.is_number_unsigned())
    s += std::to_string(v.get<std::uint64_t>());
  else if (v.is_number_integer())
    s += std::to_string(v.get<std::int64_t>());
  else if (v.is_number_float())
    s += fmt::format("{:.17g}", v.get<double>());
  else if (v.is_string())
    s += v.get<std::string>();
  else if (!v.is_null())
    s += v.dump();
}
}  // namespace

void CsvStage::process(StageIO& io) {
  const MessagePtr& m = io.get(in_);
  const nlohmann::json fields = m->fields();
  if (!header_written_) {
    for (const auto& [k, v] : fields.items()) columns_.push_back(k);
    std::string header = "tick,stamp,camera";
    for (const auto& c : columns_) header += ',' + c;
    out_->write(header + '\n');
    header_written_ = true;
  }
  row_.clear();
  row_ += fmt::format("{},{:.17g},{}", m->tick, m->stamp, m->camera);
  for (const auto& c : columns_) {
    row_ += ',';
    if (const auto it = fields.find(c); it != fields.end()) append_value(row_, *it);
  }
  row_ += '\n';
  out_->write(row_);
}

void CsvStage::finish() {
  if (out_) out_->close();
}

RGBDFLOW_REGISTER_STAGE(CsvStage);

}  // namespace rgbdflow::io
