// Frame-rate pacing of sources in realtime mode: tick t is released no earlier than start + t / fps.
#pragma once

#include <rgbdflow/stage.hpp>

#include <chrono>
#include <cstdint>

namespace rgbdflow::capture {

class Pacer {
 public:
  // The run whose stop requests end a wait (configure()'s context).
  void bind(const StageContext& ctx) { ctx_.stop = ctx.stop; }

  // Waits until the tick's due time (measured from the first call), or until the run is asked to
  // stop (ctx.stop): a gap in a recording's stamps does not hold a Ctrl-C back.
  void wait(double seconds_from_start) {
    const auto now = std::chrono::steady_clock::now();
    if (!started_) {
      start_ = now - std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(seconds_from_start));
      started_ = true;
      return;
    }
    const auto due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double>(seconds_from_start));
    if (due > now) ctx_.sleep_until(due);
  }

  // Sleeps `seconds`, or until a stop request.
  void sleep_for(double seconds) {
    ctx_.sleep_until(std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                            std::chrono::duration<double>(seconds)));
  }

 private:
  StageContext ctx_;
  bool started_ = false;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace rgbdflow::capture
