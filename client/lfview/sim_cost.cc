#include "client/lfview/sim_cost.h"

#include <time.h>

#include <chrono>
#include <cmath>
#include <sstream>

#include "common/util/flags.h"

namespace lf::view {

StatusOr<CostSchedule> CostSchedule::Parse(const std::string& text) {
  CostSchedule s;
  std::stringstream in(text);
  std::string item;
  int index = 0;
  while (std::getline(in, item, ',')) {
    std::string factor_text = item, frame_text;
    bool has_at = false;
    if (auto at = item.find('@'); at != std::string::npos) {
      has_at = true;
      factor_text = item.substr(0, at);
      frame_text = item.substr(at + 1);
    }
    double factor = 0;
    if (!ParseDouble(factor_text, &factor) || !std::isfinite(factor) || factor < 1.0 || factor > 1000.0) {
      return Status::InvalidArgument("--simulate-cost: item '" + item +
                                     "': factor must be a number in [1, 1000]");
    }
    int64_t frame = 0;
    if (has_at && (!ParseInt64(frame_text, &frame) || frame < 0)) {
      return Status::InvalidArgument("--simulate-cost: item '" + item + "': frame must be an integer >= 0");
    }
    if (index == 0 && frame != 0) s.steps_.push_back({0, 1.0});
    if (!s.steps_.empty() && frame <= s.steps_.back().frame && !(index == 0 && frame == 0)) {
      return Status::InvalidArgument("--simulate-cost: item '" + item + "': frames must increase");
    }
    s.steps_.push_back({frame, factor});
    ++index;
  }
  if (index == 0) return Status::InvalidArgument("--simulate-cost: empty schedule");
  return s;
}

double CostSchedule::FactorAt(long long frame) const {
  double f = 1.0;
  for (const auto& st : steps_) {
    if (st.frame <= frame) f = st.factor; else break;
  }
  return f;
}

double NowMs() {
  using namespace std::chrono;
  return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1000.0 + ts.tv_nsec / 1e6;
}

void BusyWaitCpuUntil(double start_ms, double total_ms) {
  while (ThreadCpuMs() - start_ms < total_ms) {
  }
}

void BusyWaitUntil(double start_ms, double total_ms) {
  while (NowMs() - start_ms < total_ms) {
    // spin: a sleep would hand the core away and overshoot by a scheduler tick
  }
}

}  // namespace lf::view
