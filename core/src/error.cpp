#include <rgbdflow/error.hpp>

namespace rgbdflow {
namespace {
std::string join(const std::vector<Problem>& problems) {
  std::string s;
  for (const auto& p : problems) {
    if (!s.empty()) s += '\n';
    s += p.to_string();
  }
  return s;
}
}  // namespace

std::string Problem::to_string() const {
  std::string s;
  if (!file.empty()) s += file + ": ";
  if (!pointer.empty()) {
    // "/params/theta = -1. Violated ..." reads better than "/params/theta: = -1. ..."
    s += pointer + (message.starts_with("= ") ? " " : ": ");
  }
  return s + message;
}

InputError::InputError(std::vector<Problem> problems)
    : std::runtime_error(join(problems)), problems_(std::move(problems)) {}

InputError::InputError(std::string file, std::string pointer, std::string message)
    : InputError(std::vector<Problem>{{std::move(file), std::move(pointer), std::move(message)}}) {}

}  // namespace rgbdflow
