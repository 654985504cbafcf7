#include "core/progress.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>

namespace lipbench {

bool Progress::default_enabled() {
  return isatty(STDERR_FILENO) != 0 && std::getenv("LIPBENCH_NO_PROGRESS") == nullptr;
}

Progress::Progress(std::string label, int64_t total) : Progress(std::move(label), total, default_enabled()) {}

Progress::Progress(std::string label, int64_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled),
      start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

Progress::~Progress() { done(); }

void Progress::tick(int64_t n) {
  count_ += n;
  draw(false);
}

void Progress::set_status(std::string status) {
  status_ = std::move(status);
  draw(false);
}

void Progress::draw(bool force) {
  if (!enabled_ || finished_) return;
  auto now = std::chrono::steady_clock::now();
  if (!force && now - last_draw_ < std::chrono::milliseconds(100) && count_ != total_) return;
  last_draw_ = now;
  double secs = std::chrono::duration<double>(now - start_).count();
  if (total_ > 0) {
    constexpr int kWidth = 30;
    int filled = static_cast<int>(kWidth * count_ / total_);
    std::string bar(static_cast<size_t>(filled), '#');
    bar.resize(kWidth, '.');
    std::fprintf(stderr, "\r%s [%s] %lld/%lld %.1fs %s\x1b[K", label_.c_str(), bar.c_str(),
                 static_cast<long long>(count_), static_cast<long long>(total_), secs, status_.c_str());
  } else {
    std::fprintf(stderr, "\r%s %lld %.1fs %s\x1b[K", label_.c_str(), static_cast<long long>(count_), secs,
                 status_.c_str());
  }
  std::fflush(stderr);
}

void Progress::done() {
  if (finished_) return;
  draw(true);
  finished_ = true;
  if (enabled_) std::fputc('\n', stderr);
}

}  // namespace lipbench
