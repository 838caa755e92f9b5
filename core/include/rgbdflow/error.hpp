// rgbdflow/error.hpp: errors in user input (graphs, rigs, parameters, files).
//
// Every problem names the file, the JSON pointer of the bad field (empty when the whole file is
// meant) and what was wrong; validation collects all problems and throws them together, and the
// CLI prints one line per problem and exits with code 2.
#pragma once

#include <rgbdflow/export.hpp>

#include <stdexcept>
#include <string>
#include <vector>

namespace rgbdflow {

struct RGBDFLOW_API Problem {
  std::string file;     // as the user named it, or "" for the command line
  std::string pointer;  // JSON pointer, e.g. "/nodes/3/params/theta"; "" for the whole file
  std::string message;  // what is wrong and, where known, what was expected

  // "file: /pointer: message", or the shorter forms when file or pointer is empty; a message
  // that starts with "= " (a bad value) follows the pointer after a space.
  std::string to_string() const;
};

class RGBDFLOW_API InputError : public std::runtime_error {
 public:
  explicit InputError(std::vector<Problem> problems);
  InputError(std::string file, std::string pointer, std::string message);
  const std::vector<Problem>& problems() const { return problems_; }

 private:
  std::vector<Problem> problems_;
};

// A stage failed while the graph ran; names the node, the stage and the tick.
class RGBDFLOW_API RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace rgbdflow
