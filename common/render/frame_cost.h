// Frame-rate cost model for SPP rendering (the paper's adaptive frame-rate
// control): how long a frame takes at a pencil level, and from a time budget
// the deepest level to draw. The viewer's controller calls ChooseSppLevel each
// frame and CalibrateFrameCost with the time it measured.
//
//   pencils in view  = 20 * 4^level * (frustum solid angle / 4 pi)
//   polygons         = pencils in view * PolygonsPerPencil(kernel)
//   predicted time   = fixed + pixel * pixels + polygon[dc][kernel] * polygons
//
// The frustum's solid angle (a rectangular pyramid with half-angles a, b) is
// 4 asin(sin a sin b). Calibration attributes the measured time, less the
// fixed and per-pixel parts, to the polygons and moves that kernel's
// per-polygon cost towards it by an exponential moving average.
#pragma once

#include <array>
#include <cstdint>

#include "common/render/render_spp.h"

namespace lf {

struct FrameCostModel {
  double fixed_seconds = 2e-4;
  double pixel_seconds = 4e-9;
  // [depth_correct][kernel] seconds per polygon; starting guesses that
  // calibration replaces with measurements.
  std::array<std::array<double, 3>, 2> polygon_seconds{{{2e-6, 4e-6, 1e-5}, {2e-5, 3e-5, 5e-5}}};
  double smoothing = 0.3;  // weight of a new measurement, in (0, 1]
};

struct FrameShape {
  double fov_y_deg = 40.0;
  double aspect = 1.0;     // width / height
  int64_t pixels = 300 * 300;
};

// 1 (constant), 6 (linear-small: 3 quadrilaterals), 12 (linear-large).
int PolygonsPerPencil(SppKernel k);
// Solid angle (steradians) of the view frustum; 0 for non-finite or
// non-positive inputs, at most 2 pi.
double FrustumSolidAngle(double fov_y_deg, double aspect);
// Expected pencils in view at a level (at least 1 when the frustum is not empty).
double PencilsInView(int level, double solid_angle);
double PredictFrameSeconds(const FrameCostModel& m, int level, SppKernel k, bool depth_correct, const FrameShape& s);

struct LevelChoice {
  int level = 0;
  double predicted_seconds = 0;
  double pencils = 0;
  double polygons = 0;
  bool fits = false;  // false: even level 0 exceeds the budget (level 0 returned)
};
// The deepest level in [0, max_level] whose prediction fits budget_seconds.
// Prediction grows with the level, so this is a search from the top.
LevelChoice ChooseSppLevel(const FrameCostModel& m, double budget_seconds, int max_level, SppKernel k,
                           bool depth_correct, const FrameShape& s);
// Updates the kernel's per-polygon cost from one measured frame. Returns false
// (and changes nothing) for a measurement that is not finite and positive.
bool CalibrateFrameCost(FrameCostModel* m, int level, SppKernel k, bool depth_correct, const FrameShape& s,
                        double measured_seconds);

}  // namespace lf
