// Internal: times the stages of a job one after another into a list of StageTime, and reports
// each stage's start to a progress callback.
#pragma once

#include <chrono>
#include <string>
#include <utility>
#include <vector>

#include "surfelwave/mapping.h"

namespace surfelwave {

class StageClock {
 public:
  StageClock(std::vector<StageTime>& out, ProgressCallback progress) : out_(out), progress_(std::move(progress)) {}
  void begin(const std::string& stage, double fraction) {
    finish();
    stage_ = stage;
    start_ = std::chrono::steady_clock::now();
    if (progress_) progress_(stage, fraction);
  }
  void finish() {
    if (stage_.empty()) return;
    out_.push_back({stage_, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count()});
    stage_.clear();
  }

 private:
  std::vector<StageTime>& out_;
  ProgressCallback progress_;
  std::string stage_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace surfelwave
