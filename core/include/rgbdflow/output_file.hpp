// rgbdflow/output_file.hpp: output files that are complete or say why not: a whole file written
// atomically, and a streamed file whose every write is checked.
#pragma once

#include <rgbdflow/export.hpp>

#include <cstdio>
#include <filesystem>
#include <string_view>

namespace rgbdflow {

// Writes `content` to `target` through a temporary file in the same folder: every write and the
// close are checked, the data is flushed to the disk (fsync), and only then is the temporary
// renamed over the target, so a full disk, an I/O error or a kill leaves the old file (or none)
// and never a torn one. The target must be absent or a regular file: a symlink, a device or a
// folder at that path is refused (never replaced). Throws std::runtime_error naming the file
// and the system's reason (e.g. "No space left on device"); the temporary is removed.
RGBDFLOW_API void write_file_atomically(const std::filesystem::path& target, std::string_view content);

// A file written as a stream (a sink's CSV or trajectory): every write, the flush and the close
// are checked, and a failure throws std::runtime_error "cannot write FILE: REASON" (e.g. "No
// space left on device"), which fails the run with the file named. With `partial`, the data
// goes to FILE.partial, renamed to FILE by close(): a run that crashed or failed leaves no file
// that looks complete. Once a write has failed the stream is torn: close() throws and never
// renames it, even when the disk has room again by then (the .partial file stays for inspection).
class RGBDFLOW_API OutputFile {
 public:
  explicit OutputFile(std::filesystem::path path, bool partial = false);
  ~OutputFile();  // closes without throwing; a partial file keeps its .partial name (removed if empty)
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  void write(std::string_view s);
  void print(const char* format, ...) __attribute__((format(printf, 2, 3)));
  void close();  // flush, close (and rename); throws on failure or after a failed write; a no-op once closed
  bool is_open() const { return file_ != nullptr; }
  const std::filesystem::path& path() const { return path_; }

 private:
  [[noreturn]] void fail(const char* what) const;
  std::filesystem::path path_, writing_;
  std::FILE* file_ = nullptr;
  bool torn_ = false;  // a write failed: the contents are incomplete
};

}  // namespace rgbdflow
