#pragma once
/// \file progress.hpp
/// A progress reporter for long loops: a bar on stderr when stderr is a terminal, silent
/// otherwise (logs and CI stay clean).
///
///   Progress p("eval", sequences.size());
///   for (...) { ...; p.tick(); }
///   p.done();
#include <chrono>
#include <cstdint>
#include <string>

namespace lipbench {

class Progress {
 public:
  /// `total` 0 means unknown. `enabled` defaults to isatty(stderr) and LIPBENCH_NO_PROGRESS unset.
  Progress(std::string label, int64_t total);
  Progress(std::string label, int64_t total, bool enabled);
  ~Progress();
  void tick(int64_t n = 1);
  /// Optional text after the bar (e.g. the current loss).
  void set_status(std::string status);
  void done();
  bool enabled() const noexcept { return enabled_; }
  /// Whether a bar would be drawn by default (stderr is a terminal, LIPBENCH_NO_PROGRESS unset).
  static bool default_enabled();

 private:
  void draw(bool force);
  std::string label_;
  std::string status_;
  int64_t total_;
  int64_t count_ = 0;
  bool enabled_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace lipbench
