// A progress bar with elapsed and remaining time on stderr, drawn only when
// stderr is a terminal (every program reports progress this way).  Add() is
// thread-safe and cheap; redraws happen at most every 0.2 s.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

#include "common/core/progress_sink.h"

namespace filmcolor {

class ProgressBar final : public ProgressSink {
 public:
  // enabled = -1: draw when stderr is a terminal; 0: never; 1: always.
  ProgressBar(std::string label, std::size_t total, int enabled = -1);
  ~ProgressBar();
  void Add(std::size_t n) override;
  void Finish() override;

 private:
  void Draw(std::size_t done);
  std::string label_;
  std::size_t total_;
  bool enabled_;
  std::atomic<std::size_t> done_{0};
  std::mutex mutex_;
  std::chrono::steady_clock::time_point start_, last_draw_;
  bool finished_ = false;
};

}  // namespace filmcolor
