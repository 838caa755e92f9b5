// io.csv: writes any message's scalar fields (Message::fields()) as CSV, one row per tick.
// Inputs:  in  any message type
// Outputs: none (sink)
// Params:  path  string, default "out.csv"  relative to the output folder
// Columns: tick, stamp, camera, then the fields of the first message in their (sorted) order;
// numbers at %.17g, booleans as 1/0, a field missing from a later message left empty. Written as
// PATH.partial and renamed when the run finishes; every write is checked (a full disk fails the
// run, naming the file).
// Example: {"id": "csv_${camera}", "stage": "io.csv", "params": {"path": "frames_${camera}.csv"}}
#pragma once

#include <rgbdflow/output_file.hpp>
#include <rgbdflow/stage_spec.hpp>

#include <optional>
#include <string>
#include <vector>

namespace rgbdflow::io {

struct CsvOptions {
  std::filesystem::path path = "out.csv";
};

class CsvStage final : public StageOf<CsvOptions> {
 public:
  void declare(StageSpec<CsvOptions>& s) override;
  void configure(const CsvOptions& options, const StageContext& ctx) override;
  void process(StageIO& io) override;
  void finish() override;

 private:
  AnyInput in_;
  std::filesystem::path file_;
  std::optional<OutputFile> out_;
  std::vector<std::string> columns_;
  bool header_written_ = false;
  std::string row_;
};

}  // namespace rgbdflow::io
