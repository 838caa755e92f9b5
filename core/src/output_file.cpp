// Contracts in rgbdflow/output_file.hpp.
#include <rgbdflow/output_file.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdarg>
#include <cstring>
#include <stdexcept>
#include <string>

namespace rgbdflow {

namespace fs = std::filesystem;

namespace {
[[noreturn]] void fail(const fs::path& file, const std::string& what, int err) {
  throw std::runtime_error("cannot write " + file.string() + ": " + what +
                           (err ? ": " + std::string(std::strerror(err)) : ""));
}
}  // namespace

void write_file_atomically(const fs::path& target, std::string_view content) {
  struct stat st {};
  if (::lstat(target.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    fail(target,
         S_ISLNK(st.st_mode) ? "it is a symbolic link (refusing to replace it)"
                             : "it is not a regular file (refusing to replace it)",
         0);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::string tmpl = (dir / ("." + target.filename().string() + ".XXXXXX")).string();
  const int fd = ::mkstemp(tmpl.data());
  if (fd < 0) fail(target, "cannot create a temporary file in " + dir.string(), errno);
  const auto cleanup_fail = [&](const std::string& what, int err) {
    ::close(fd);
    ::unlink(tmpl.c_str());
    fail(target, what, err);
  };
  for (std::size_t done = 0; done < content.size();) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      cleanup_fail("write failed", errno);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fchmod(fd, 0644) != 0) cleanup_fail("chmod failed", errno);
  if (::fsync(fd) != 0) cleanup_fail("flushing to the disk failed", errno);
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmpl.c_str());
    fail(target, "close failed", err);
  }
  if (::rename(tmpl.c_str(), target.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmpl.c_str());
    fail(target, "rename failed", err);
  }
  // The rename itself is durable once the folder is flushed (best effort: not every filesystem
  // can fsync a folder).
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

OutputFile::OutputFile(fs::path path, bool partial) : path_(std::move(path)), writing_(path_) {
  if (partial) writing_ += ".partial";
  if (writing_.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(writing_.parent_path(), ec);
  }
  file_ = std::fopen(writing_.c_str(), "w");
  if (!file_) fail("cannot create the file");
}

OutputFile::~OutputFile() {
  if (!file_) return;
  // Never written (a run refused before its first tick, exit 2): an empty .partial file tells
  // nothing, so it goes. One with data stays, recognisably incomplete.
  const bool empty = std::ftell(file_) == 0;
  std::fclose(file_);
  if (empty && writing_ != path_) {
    std::error_code ec;
    fs::remove(writing_, ec);
  }
}

void OutputFile::fail(const char* what) const {
  const int err = errno;
  throw std::runtime_error("cannot write " + writing_.string() + ": " + what +
                           (err ? ": " + std::string(std::strerror(err)) : ""));
}

void OutputFile::write(std::string_view s) {
  if (!file_) {
    errno = 0;
    fail("the file is closed");
  }
  if (std::fwrite(s.data(), 1, s.size(), file_) != s.size()) {
    torn_ = true;
    fail("write failed");
  }
}

void OutputFile::print(const char* format, ...) {
  char small[512];
  va_list args;
  va_start(args, format);
  va_list copy;
  va_copy(copy, args);
  const int n = std::vsnprintf(small, sizeof small, format, args);
  va_end(args);
  if (n < 0) {
    va_end(copy);
    errno = 0;
    fail("bad format");
  }
  if (static_cast<std::size_t>(n) < sizeof small) {
    va_end(copy);
    write(std::string_view(small, static_cast<std::size_t>(n)));
    return;
  }
  std::string big(static_cast<std::size_t>(n) + 1, '\0');
  std::vsnprintf(big.data(), big.size(), format, copy);
  va_end(copy);
  big.pop_back();
  write(big);
}

void OutputFile::close() {
  if (!file_) return;
  std::FILE* f = file_;
  file_ = nullptr;
  if (torn_ || std::ferror(f)) {
    std::fclose(f);
    errno = 0;
    fail("an earlier write failed, so the file is incomplete (not renamed)");
  }
  if (std::fflush(f) != 0) {
    const int err = errno;
    std::fclose(f);
    errno = err;
    fail("write failed");
  }
  if (std::fclose(f) != 0) fail("close failed");
  if (writing_ != path_) {
    std::error_code ec;
    fs::rename(writing_, path_, ec);
    if (ec) {
      errno = ec.value();
      fail(("cannot rename it to " + path_.string()).c_str());
    }
  }
}

}  // namespace rgbdflow
