// Frame-rate cost model: see frame_cost.h.
#include "common/render/frame_cost.h"

#include <algorithm>
#include <cmath>

namespace lf {

int PolygonsPerPencil(SppKernel k) {
  switch (k) {
    case SppKernel::kConstant: return 1;
    case SppKernel::kLinearSmall: return 6;
    case SppKernel::kLinearLarge: return 12;
  }
  return 1;
}

double FrustumSolidAngle(double fov_y_deg, double aspect) {
  if (!(fov_y_deg > 0) || !(aspect > 0) || !std::isfinite(fov_y_deg) || !std::isfinite(aspect)) return 0;
  double b = std::min(fov_y_deg, 179.999) * M_PI / 360.0;
  double a = std::atan(std::tan(b) * aspect);
  return std::min(2 * M_PI, 4.0 * std::asin(std::sin(a) * std::sin(b)));
}

double PencilsInView(int level, double solid_angle) {
  if (!(solid_angle > 0)) return 0;
  level = std::clamp(level, 0, 30);
  double n = 20.0 * std::ldexp(1.0, 2 * level) * solid_angle / (4 * M_PI);
  return std::max(1.0, n);
}

double PredictFrameSeconds(const FrameCostModel& m, int level, SppKernel k, bool dc, const FrameShape& s) {
  double polys = PencilsInView(level, FrustumSolidAngle(s.fov_y_deg, s.aspect)) * PolygonsPerPencil(k);
  return m.fixed_seconds + m.pixel_seconds * static_cast<double>(std::max<int64_t>(s.pixels, 0)) +
         m.polygon_seconds[dc ? 1 : 0][static_cast<int>(k)] * polys;
}

LevelChoice ChooseSppLevel(const FrameCostModel& m, double budget, int max_level, SppKernel k, bool dc,
                           const FrameShape& s) {
  LevelChoice c;
  max_level = std::clamp(max_level, 0, 30);
  double omega = FrustumSolidAngle(s.fov_y_deg, s.aspect);
  for (int l = max_level; l >= 0; --l) {
    double t = PredictFrameSeconds(m, l, k, dc, s);
    if (t <= budget || l == 0) {
      c.level = l;
      c.predicted_seconds = t;
      c.pencils = PencilsInView(l, omega);
      c.polygons = c.pencils * PolygonsPerPencil(k);
      c.fits = t <= budget;
      return c;
    }
  }
  return c;
}

bool CalibrateFrameCost(FrameCostModel* m, int level, SppKernel k, bool dc, const FrameShape& s, double measured) {
  if (!(measured > 0) || !std::isfinite(measured)) return false;
  double polys = PencilsInView(level, FrustumSolidAngle(s.fov_y_deg, s.aspect)) * PolygonsPerPencil(k);
  if (!(polys > 0)) return false;
  double rest = measured - m->fixed_seconds - m->pixel_seconds * static_cast<double>(std::max<int64_t>(s.pixels, 0));
  double per = std::max(rest, 0.05 * measured) / polys;  // never calibrate to free polygons
  double& cur = m->polygon_seconds[dc ? 1 : 0][static_cast<int>(k)];
  double a = std::clamp(m->smoothing, 1e-6, 1.0);
  cur = (1 - a) * cur + a * per;
  return true;
}

}  // namespace lf
