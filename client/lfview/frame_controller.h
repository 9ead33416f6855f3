// Adaptive frame-rate control: a closed loop that picks how much detail to draw
// so that frames stay near a target time.
//
// The renderer describes its detail knob as a number q in [q_min, q_max] (the
// "depth": SPP pencil level with a fractional part = share of pencils refined
// one level further; 2SP level with the resolution tied to it) and a cost model
// units(q), monotone non-decreasing in q: the work a frame at detail q takes
// (SPP: pencils in view x polygons per pencil of the kernel; 2SP: pixels x
// samples per pixel x tree depth). The controller keeps one calibrated number,
// milliseconds per unit, from measured frame times, and chooses the q whose
// predicted time ms_per_unit * units(q) meets the budget.
//
// Convergence: if the true cost is a + b * units (a = fixed overhead), the
// iteration u' = T u / (a + b u) has the fixed point a + b u = T and contracts
// by a / T per frame, so it settles within a few frames and recalibrates by
// itself when the cost per unit changes (another machine, another kernel,
// --simulate-cost). The estimate is smoothed in log space, which damps noisy
// single frames without biasing a steady state.
#pragma once

#include <algorithm>
#include <cmath>

namespace lf::view {

class FrameRateController {
 public:
  // REQUIRES: target_fps > 0.
  explicit FrameRateController(double target_fps, double smoothing = 0.35)
      : target_ms_(1000.0 / target_fps), alpha_(smoothing) {}

  void set_target_fps(double fps) {
    if (fps > 0 && std::isfinite(fps)) target_ms_ = 1000.0 / fps;
  }
  double target_ms() const { return target_ms_; }
  double target_fps() const { return 1000.0 / target_ms_; }
  // Milliseconds per cost unit; 0 until the first observation.
  double ms_per_unit() const { return calibrated_ ? std::exp(log_ms_per_unit_) : 0.0; }
  bool calibrated() const { return calibrated_; }
  // Forget the calibration (e.g. the renderer changed from GPU to CPU).
  void Reset() { calibrated_ = false; }

  // Records a frame that drew `units` of work in `frame_ms`. Non-finite or
  // non-positive values are ignored.
  void Observe(double units, double frame_ms) {
    if (!(units > 0) || !(frame_ms > 0) || !std::isfinite(units) || !std::isfinite(frame_ms)) return;
    double sample = std::log(frame_ms / units);
    if (!calibrated_) {
      log_ms_per_unit_ = sample;
      calibrated_ = true;
    } else {
      // One wild frame (a page fault, another process) moves the estimate by at
      // most a factor of 4 before smoothing.
      sample = std::clamp(sample, log_ms_per_unit_ - kLog4, log_ms_per_unit_ + kLog4);
      log_ms_per_unit_ += alpha_ * (sample - log_ms_per_unit_);
    }
  }

  // The units a frame may spend: target / ms_per_unit; +inf before calibration.
  double BudgetUnits() const {
    if (!calibrated_) return INFINITY;
    return target_ms_ / ms_per_unit();
  }

  // Picks q in [q_min, q_max]: the largest q with units(q) <= BudgetUnits()
  // (q_min if even that is over budget). Before the first observation returns
  // q_min, so the first frame is the cheapest. `units` must be monotone
  // non-decreasing; it is called about 40 times.
  template <class UnitsFn>
  double Choose(double q_min, double q_max, UnitsFn&& units) const {
    if (!(q_max > q_min)) return q_min;
    if (!calibrated_) return q_min;
    double budget = BudgetUnits();
    if (units(q_max) <= budget) return q_max;
    if (units(q_min) >= budget) return q_min;
    double lo = q_min, hi = q_max;  // units(lo) < budget < units(hi)
    for (int i = 0; i < 40 && hi - lo > 1e-4; ++i) {
      double mid = 0.5 * (lo + hi);
      if (units(mid) <= budget) lo = mid; else hi = mid;
    }
    return lo;
  }

 private:
  static constexpr double kLog4 = 1.3862943611198906;
  double target_ms_;
  double alpha_;
  bool calibrated_ = false;
  double log_ms_per_unit_ = 0;
};

}  // namespace lf::view
