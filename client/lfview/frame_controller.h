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
#include <string>
#include <vector>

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
    return ChooseWithin(q_min, q_max, BudgetUnits(), units);
  }

  // The largest q in [q_min, q_max] with units(q) <= budget (q_min if none).
  template <class UnitsFn>
  static double ChooseWithin(double q_min, double q_max, double budget, UnitsFn&& units) {
    if (!(q_max > q_min)) return q_min;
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

// A way of drawing besides the depth: the kernel and depth correction, with
// its expected quality as a bonus in depth units (levels).
struct DrawMode {
  std::string kernel;
  bool depth_correct = false;
  double quality_bonus = 0;
};

// Expected quality of a kernel or of depth correction, in levels, for the
// ordering of (depth, kernel, depth correction): quality = depth + bonus.
// From the measured PSNR (README, SPP tables: linear-small +0.5-0.9 dB and
// linear-large +0.9-1.4 dB over constant, about what one level adds at levels
// 2-3; depth correction on a 256-texel textured mesh at level 4: 29.5 dB
// constant, 34.8 dB linear-large + depth correction): linear-small 0.5,
// linear-large (and 2SP linear) 1.0, depth correction 1.0. Unknown kernels 0.
inline double KernelQualityBonus(const std::string& kernel) {
  if (kernel == "linear-small") return 0.5;
  if (kernel == "linear-large" || kernel == "linear") return 1.0;
  return 0.0;
}
inline constexpr double kDepthCorrectionBonus = 1.0;

// The modes of a view: every kernel, each also with depth correction when the
// model supports it; sorted by quality bonus (cheapest-looking first: the
// first mode is the first frame's).
inline std::vector<DrawMode> MakeDrawModes(const std::vector<std::string>& kernels, bool depth_correction) {
  std::vector<DrawMode> modes;
  for (const auto& k : kernels) {
    modes.push_back({k, false, KernelQualityBonus(k)});
    if (depth_correction) modes.push_back({k, true, KernelQualityBonus(k) + kDepthCorrectionBonus});
  }
  std::stable_sort(modes.begin(), modes.end(),
                   [](const DrawMode& a, const DrawMode& b) { return a.quality_bonus < b.quality_bonus; });
  return modes;
}

// Chooses the depth and the draw mode together: the (mode, depth) of the
// highest expected quality (depth + the mode's bonus) whose predicted time
// fits the target. Calibration: log(ms per unit of mode m) = g + rel[m], with
// g the machine's current speed (moved by every frame, so a cost change seen
// in one mode applies to all at once) and rel[m] the mode's own offset
// (learnt from its frames only; 0 for a mode not drawn yet, whose units
// already hold the cost model's kernel and depth-correction factors). Ties go
// to the cheaper prediction; when nothing fits, the mode with the cheapest
// predicted frame at q_min. The first frame is mode 0 at q_min.
class ModeController {
 public:
  struct Choice {
    int mode = 0;
    double depth = 0;
  };

  explicit ModeController(double target_fps, double smoothing = 0.35)
      : target_ms_(1000.0 / target_fps), alpha_(smoothing) {}

  // Sets the modes (and forgets every calibration).
  void SetModes(std::vector<DrawMode> modes) {
    modes_ = std::move(modes);
    rel_.assign(modes_.size(), 0.0);
    calibrated_ = false;
  }
  const std::vector<DrawMode>& modes() const { return modes_; }
  void set_target_fps(double fps) {
    if (fps > 0 && std::isfinite(fps)) target_ms_ = 1000.0 / fps;
  }
  double target_ms() const { return target_ms_; }
  bool calibrated() const { return calibrated_; }
  void Reset() { SetModes(std::move(modes_)); }

  // Records a frame of `mode` that drew `units` in `frame_ms` (bad values ignored).
  void Observe(int mode, double units, double frame_ms) {
    if (mode < 0 || mode >= static_cast<int>(modes_.size())) return;
    if (!(units > 0) || !(frame_ms > 0) || !std::isfinite(units) || !std::isfinite(frame_ms)) return;
    double sample = std::log(frame_ms / units);
    if (!calibrated_) {
      g_ = sample;
      calibrated_ = true;
      return;
    }
    double e = std::clamp(sample - (g_ + rel_[mode]), -kLog4, kLog4);
    g_ += alpha_ * e;
    rel_[mode] += alpha_ * (1.0 - alpha_) * e;  // the residual left after g moved
  }
  // Milliseconds per unit predicted for `mode` (0 before the first frame).
  double ms_per_unit(int mode) const {
    if (!calibrated_ || mode < 0 || mode >= static_cast<int>(modes_.size())) return 0.0;
    return std::exp(g_ + rel_[mode]);
  }

  // units(mode, q): the cost model of `mode` at depth q (monotone in q).
  template <class UnitsFn>
  Choice Choose(double q_min, double q_max, UnitsFn&& units) const {
    Choice best;
    if (modes_.empty() || !calibrated_) return best;
    double best_quality = -INFINITY, best_ms = INFINITY, cheapest_ms = INFINITY;
    Choice cheapest;
    for (int m = 0; m < static_cast<int>(modes_.size()); ++m) {
      const double mpu = ms_per_unit(m);
      auto u = [&](double q) { return units(m, q); };
      const double at_min = mpu * u(q_min);
      if (at_min < cheapest_ms) {
        cheapest_ms = at_min;
        cheapest = {m, q_min};
      }
      if (!(at_min <= target_ms_)) continue;
      double q = FrameRateController::ChooseWithin(q_min, q_max, target_ms_ / mpu, u);
      double quality = q + modes_[m].quality_bonus;
      double ms = mpu * u(q);
      if (quality > best_quality + 1e-9 || (std::abs(quality - best_quality) <= 1e-9 && ms < best_ms)) {
        best_quality = quality;
        best_ms = ms;
        best = {m, q};
      }
    }
    return std::isfinite(best_quality) ? best : cheapest;
  }

 private:
  static constexpr double kLog4 = 1.3862943611198906;
  double target_ms_;
  double alpha_;
  std::vector<DrawMode> modes_;
  std::vector<double> rel_;
  bool calibrated_ = false;
  double g_ = 0;
};

}  // namespace lf::view
