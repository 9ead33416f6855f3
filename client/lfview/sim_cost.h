// --simulate-cost: multiplies the drawing cost of each frame so the frame-rate
// controller can be exercised on any machine. After a frame's real drawing took
// d ms (GPU finished), the viewer busy-waits until X * d ms have passed, so the
// measured frame_ms really grows by the factor.
//
// A schedule changes the factor during a run: "FACTOR[@FRAME],FACTOR@FRAME,...",
// e.g. "2,8@60,2@120" = factor 2 from frame 0, 8 from frame 60, 2 from 120.
#pragma once

#include <string>
#include <vector>

#include "common/util/status.h"

namespace lf::view {

class CostSchedule {
 public:
  CostSchedule() = default;  // factor 1 throughout
  // Errors name the bad item: factors must be finite and in [1, 1000], frames
  // non-negative and increasing.
  static StatusOr<CostSchedule> Parse(const std::string& text);

  double FactorAt(long long frame) const;
  bool active() const { return !steps_.empty(); }

 private:
  struct Step { long long frame; double factor; };
  std::vector<Step> steps_;  // sorted by frame, first at frame 0
};

// Spins until `total_ms` have passed since `start_ms` on the steady clock
// (NowMs()). Returns immediately when that time is already past.
void BusyWaitUntil(double start_ms, double total_ms);
// Milliseconds on std::chrono::steady_clock.
double NowMs();
// CPU time of the calling thread in milliseconds (CLOCK_THREAD_CPUTIME_ID):
// the --clock cpu measure, blind to time the thread spends preempted on a
// shared machine (and to work done by other threads, such as llvmpipe's).
double ThreadCpuMs();
// Spins until the calling thread has used `total_ms` of CPU since `start_ms`
// (ThreadCpuMs()).
void BusyWaitCpuUntil(double start_ms, double total_ms);

}  // namespace lf::view
