// The helpers of the end-to-end suites: the rgbdflow CLI run in a shell from the source folder.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace e2e {

namespace fs = std::filesystem;

inline const fs::path kSource = RGBDFLOW_SOURCE_DIR;
inline const fs::path kCli = RGBDFLOW_CLI;

struct Result {
  int code = -1;
  std::string output;  // stdout and stderr together
};

// Runs a shell script in the source folder (graphs use paths relative to their own folder),
// with $RGBDFLOW naming the CLI; captures stdout and stderr together.
inline Result shell(const std::string& script) {
  const fs::path log = fs::temp_directory_path() / ("rgbdflow_e2e_" + std::to_string(::getpid()) + ".log");
  const std::string cmd = "cd '" + kSource.string() + "' && ( RGBDFLOW='" + kCli.string() + "'; " + script + " ) > '" +
                          log.string() + "' 2>&1";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.output = ss.str();
  fs::remove(log);
  return r;
}

inline Result rgbdflow(const std::string& args) { return shell("\"$RGBDFLOW\" " + args); }

inline std::string read_file(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace e2e
