// SPP rendering: watertight pencil triangles, accuracy against the ground
// truth, depth correction, kernels, progressive prefixes, thread
// determinism, numerical extremes; the frame-rate cost model.
#include <cmath>

#include <gtest/gtest.h>

#include "common/acquire/ground_truth.h"
#include "common/render/frame_cost.h"
#include "common/render/metrics.h"
#include "common/render/render_spp.h"
#include "tests/model/spp_test_util.h"

namespace lf {
namespace {

using model::SppModel;
using namespace testing;  // the SPP test helpers (tests/model/spp_test_util.h)

const SppModel& TorusL2() {
  static SppModel m = MustLoad(MustBuild("torus", Tiny(2, 48)).file);
  return m;
}

Camera View(int i, int size = 64) { return StandardViewpoints(size, size)[i]; }

double Psnr(const std::string& scene, const SppModel& m, const Camera& cam, const SppRenderOptions& o) {
  static std::map<std::string, Image> truth_cache;
  std::string key = scene + std::to_string(cam.eye.x) + "," + std::to_string(cam.eye.y) + "," +
                    std::to_string(cam.eye.z) + "," + std::to_string(cam.width);
  auto it = truth_cache.find(key);
  if (it == truth_cache.end())
    it = truth_cache.emplace(key, RenderGroundTruth(testing::SceneTracer(scene), cam, 0, 2)).first;
  Image img = RenderSpp(m, cam, o);
  return PsnrDb(it->second, img);
}

bool AllFinite(const Image& img) {
  for (float v : img.rgb)
    if (!std::isfinite(v)) return false;
  return true;
}

TEST(SppRender, TrianglesTileTheScreen) {
  const SppModel& m = TorusL2();
  for (int i = 0; i < 8; ++i) {
    SppRenderStats st;
    Image img = RenderSpp(m, View(i, 80), {}, &st);
    EXPECT_EQ(st.pixels, 80 * 80) << "view " << i << ": holes or double coverage";
    EXPECT_EQ(st.level_drawn, 2);
  }
  // Across levels (adaptive model: T-junctions between levels).
  auto o = Tiny(3, 16);
  o.adaptive = true;
  o.max_pencils = 200;
  SppModel a = MustLoad(MustBuild("torus", o).file);
  for (int i = 0; i < 8; ++i) {
    SppRenderStats st;
    RenderSpp(a, View(i, 80), {}, &st);
    EXPECT_LE(st.pixels, 80 * 80);
    EXPECT_GE(st.pixels, 80 * 80 - 8) << "view " << i;
  }
}

TEST(SppRender, TriangleListForTheGpu) {
  const SppModel& m = TorusL2();
  SppRenderStats st;
  auto tris = CollectSppTriangles(m, View(3, 100), -1, &st);
  ASSERT_FALSE(tris.empty());
  EXPECT_EQ(static_cast<int64_t>(tris.size()), st.pencils_drawn);
  EXPECT_EQ(st.dropped, 0);
  for (const auto& t : tris) {
    ASSERT_GE(t.pencil, 0);
    for (int k = 0; k < 3; ++k) {
      EXPECT_GT(t.view_z[k], 0);
      EXPECT_TRUE(std::isfinite(t.tex[k].x) && std::isfinite(t.tex[k].y));
      EXPECT_NEAR(glm::length(t.dirs[k]), 1.0, 1e-12);
    }
  }
  // Level 0 only: fewer triangles.
  auto coarse = CollectSppTriangles(m, View(3, 100), 0, nullptr);
  EXPECT_LT(coarse.size(), tris.size());
}

TEST(SppRender, MeasuredAngularErrorWithinTheBound) {
  const SppModel& m = TorusL2();
  for (int level = 0; level <= 2; ++level) {
    SppRenderOptions o;
    o.level = level;
    o.measure_angles = true;
    SppRenderStats st;
    RenderSpp(m, View(1, 96), o, &st);
    double bound = model::SppAngularBoundDeg(level);
    EXPECT_LE(st.max_angle_deg, bound + 0.05) << "level " << level;
    EXPECT_GE(st.max_angle_deg, 0.4 * bound) << "level " << level;
  }
}

TEST(SppRender, AngleStatisticDoesNotChangeTheImage) {
  const SppModel& m = TorusL2();
  for (int view = 0; view < 3; ++view) {
    SppRenderOptions o;
    SppRenderStats plain, measured;
    Image a = RenderSpp(m, View(view, 64), o, &plain);
    o.measure_angles = true;
    Image b = RenderSpp(m, View(view, 64), o, &measured);
    EXPECT_EQ(a.rgb, b.rgb) << "view " << view;
    EXPECT_EQ(plain.max_angle_deg, 0.0) << "constant kernel: only measured when asked";
    EXPECT_GT(measured.max_angle_deg, 0.0);
    EXPECT_EQ(plain.pixels, measured.pixels);
  }
}

// Thresholds: this model (torus, level 2, 48 texels, plane depth) measured
// 28.53 dB constant and 29.86 dB constant + depth correction, mean over the 8
// standard views at 64x64 (lftool render --standard-views, the same numbers);
// the test allows 3.5 dB of slack for the first and asks for +0.5 dB from depth
// correction (measured +1.33).
TEST(SppRender, AccuracyAgainstGroundTruth) {
  const SppModel& m = TorusL2();
  double sum = 0, sum_dc = 0;
  for (int i = 0; i < 8; ++i) {
    SppRenderOptions o;
    sum += Psnr("torus", m, View(i), o);
    o.depth_correct = true;
    sum_dc += Psnr("torus", m, View(i), o);
  }
  EXPECT_GT(sum / 8, 25.0);
  EXPECT_GT(sum_dc / 8, sum / 8 + 0.5) << "depth correction must help on a scene with depth";
}

TEST(SppRender, KernelsAndDeeperLevelsHelp) {
  const SppModel& m = TorusL2();
  double c = 0, ls = 0, ll = 0, l1 = 0;
  for (int i = 0; i < 8; ++i) {
    SppRenderOptions o;
    c += Psnr("torus", m, View(i), o);
    o.kernel = SppKernel::kLinearSmall;
    ls += Psnr("torus", m, View(i), o);
    o.kernel = SppKernel::kLinearLarge;
    ll += Psnr("torus", m, View(i), o);
    o.kernel = SppKernel::kConstant;
    o.level = 1;
    l1 += Psnr("torus", m, View(i), o);
  }
  EXPECT_GT(ls, c);
  EXPECT_GT(ll, c);
  EXPECT_GT(c, l1);
}

TEST(SppRender, ProgressivePrefixRendersCoarser) {
  auto built = MustBuild("torus", Tiny(2, 32));
  SppModel full = MustLoad(built.file), roots = MustLoad(built.file, 20), partial = MustLoad(built.file, 50);
  double pf = 0, pr = 0, pp = 0;
  for (int i = 0; i < 8; ++i) {
    pf += Psnr("torus", full, View(i), {});
    pr += Psnr("torus", roots, View(i), {});
    pp += Psnr("torus", partial, View(i), {});
  }
  EXPECT_GT(pf, pr);
  EXPECT_GE(pp, pr - 0.5);
  SppModel empty = MustLoad(built.file, 0);
  SppRenderStats st;
  Image img = RenderSpp(empty, View(0), {}, &st);
  EXPECT_EQ(st.pixels, 0);
  EXPECT_TRUE(AllFinite(img));
}

TEST(SppRender, SameImageForEveryThreadCount) {
  const SppModel& m = TorusL2();
  for (auto k : {SppKernel::kConstant, SppKernel::kLinearLarge}) {
    SppRenderOptions o;
    o.kernel = k;
    o.depth_correct = true;
    o.threads = 1;
    Image a = RenderSpp(m, View(5, 70), o);
    o.threads = 3;
    Image b = RenderSpp(m, View(5, 70), o);
    EXPECT_EQ(a.rgb, b.rgb);
  }
}

TEST(SppRender, NumericalExtremes) {
  const SppModel& m = TorusL2();
  Camera c = View(2, 32);
  for (double fov : {0.01, 1.0, 120.0, 170.0}) {
    c.fov_y_deg = fov;
    for (auto k : {SppKernel::kConstant, SppKernel::kLinearSmall, SppKernel::kLinearLarge})
      for (bool dc : {false, true}) {
        SppRenderOptions o;
        o.kernel = k;
        o.depth_correct = dc;
        Image img = RenderSpp(m, c, o);
        EXPECT_TRUE(AllFinite(img)) << "fov " << fov;
      }
  }
  c = View(2, 32);
  c.eye *= 1e6;  // very far
  c.fov_y_deg = 1e-4;
  SppRenderStats st;
  EXPECT_TRUE(AllFinite(RenderSpp(m, c, {}, &st)));
  EXPECT_EQ(st.pixels, 32 * 32);
  c = View(2, 32);
  c.eye = glm::dvec3(0.0, 0.0, 0.2);  // inside the sphere: draws what it can, no NaN
  EXPECT_TRUE(AllFinite(RenderSpp(m, c, {})));
  // Threshold extremes.
  SppRenderOptions o;
  o.depth_correct = true;
  o.tmax = 1e30;
  o.tmin = 1e30;
  EXPECT_TRUE(AllFinite(RenderSpp(m, View(0, 32), o)));
  o.tmax = 1e-3;
  o.tmin = 1e-3;
  SppRenderStats deep;
  EXPECT_TRUE(AllFinite(RenderSpp(m, View(0, 32), o, &deep)));
  EXPECT_GT(deep.triangles, 1000);
  EXPECT_LE(deep.triangles, 32 * 32 / 0.05 * 16);  // the split floor bounds the work (pencils reach off screen)
}

TEST(SppRender, KernelNames) {
  for (auto k : {SppKernel::kConstant, SppKernel::kLinearSmall, SppKernel::kLinearLarge})
    EXPECT_EQ(ParseSppKernel(SppKernelName(k)), k);
  EXPECT_FALSE(ParseSppKernel("cubic").has_value());
}

// ---- frame-rate cost model --------------------------------------------------

TEST(FrameCost, SolidAngle) {
  EXPECT_NEAR(FrustumSolidAngle(90, 1), 2 * M_PI / 3, 1e-12);
  double small = FrustumSolidAngle(0.1, 2.0);
  double rad = 0.1 * M_PI / 180;
  EXPECT_NEAR(small, rad * 2 * rad, 1e-3 * small);
  EXPECT_EQ(FrustumSolidAngle(0, 1), 0);
  EXPECT_EQ(FrustumSolidAngle(std::nan(""), 1), 0);
  EXPECT_EQ(FrustumSolidAngle(40, -1), 0);
  EXPECT_LE(FrustumSolidAngle(179.9999, 1000), 2 * M_PI);
}

TEST(FrameCost, PencilsAndPolygons) {
  double omega = FrustumSolidAngle(40, 1);
  for (int l = 1; l < 6; ++l) EXPECT_NEAR(PencilsInView(l + 1, omega) / PencilsInView(l, omega), 4.0, 1e-9);
  EXPECT_NEAR(PencilsInView(5, 4 * M_PI), 20480.0, 1e-6);
  EXPECT_EQ(PencilsInView(3, 0), 0);
  EXPECT_EQ(PolygonsPerPencil(SppKernel::kConstant), 1);
  EXPECT_GT(PolygonsPerPencil(SppKernel::kLinearLarge), PolygonsPerPencil(SppKernel::kLinearSmall));
}

TEST(FrameCost, ChoosesTheDeepestLevelThatFits) {
  FrameCostModel m;
  FrameShape s{40, 1, 512 * 512};
  auto inf = ChooseSppLevel(m, 1e30, 6, SppKernel::kConstant, false, s);
  EXPECT_EQ(inf.level, 6);
  EXPECT_TRUE(inf.fits);
  auto zero = ChooseSppLevel(m, 0, 6, SppKernel::kConstant, false, s);
  EXPECT_EQ(zero.level, 0);
  EXPECT_FALSE(zero.fits);
  auto nan = ChooseSppLevel(m, std::nan(""), 6, SppKernel::kConstant, false, s);
  EXPECT_EQ(nan.level, 0);
  EXPECT_FALSE(nan.fits);
  for (int l = 0; l <= 6; ++l) {
    double t = PredictFrameSeconds(m, l, SppKernel::kConstant, false, s);
    auto c = ChooseSppLevel(m, t * (1 + 1e-9), 6, SppKernel::kConstant, false, s);
    EXPECT_EQ(c.level, l);
    EXPECT_TRUE(c.fits);
  }
  // Costlier kernels and depth correction never choose a deeper level.
  double budget = PredictFrameSeconds(m, 4, SppKernel::kConstant, false, s);
  int lc = ChooseSppLevel(m, budget, 6, SppKernel::kConstant, false, s).level;
  int ll = ChooseSppLevel(m, budget, 6, SppKernel::kLinearLarge, false, s).level;
  int ld = ChooseSppLevel(m, budget, 6, SppKernel::kConstant, true, s).level;
  EXPECT_LE(ll, lc);
  EXPECT_LE(ld, lc);
}

TEST(FrameCost, CalibrationConvergesToMeasurements) {
  FrameCostModel m;
  FrameShape s{40, 1, 256 * 256};
  // A machine 3x slower per polygon than the model's guess.
  FrameCostModel truth = m;
  for (auto& row : truth.polygon_seconds)
    for (double& v : row) v *= 3;
  for (int i = 0; i < 60; ++i) {
    int level = i % 5 + 2;
    ASSERT_TRUE(CalibrateFrameCost(&m, level, SppKernel::kLinearSmall, false, s,
                                   PredictFrameSeconds(truth, level, SppKernel::kLinearSmall, false, s)));
  }
  for (int level = 2; level <= 6; ++level) {
    double want = PredictFrameSeconds(truth, level, SppKernel::kLinearSmall, false, s);
    EXPECT_NEAR(PredictFrameSeconds(m, level, SppKernel::kLinearSmall, false, s), want, 1e-3 * want);
  }
  // Other kernels untouched; bad measurements ignored.
  EXPECT_EQ(m.polygon_seconds[0][0], FrameCostModel().polygon_seconds[0][0]);
  FrameCostModel before = m;
  EXPECT_FALSE(CalibrateFrameCost(&m, 3, SppKernel::kConstant, false, s, std::nan("")));
  EXPECT_FALSE(CalibrateFrameCost(&m, 3, SppKernel::kConstant, false, s, -1));
  EXPECT_FALSE(CalibrateFrameCost(&m, 3, SppKernel::kConstant, false, s, INFINITY));
  EXPECT_EQ(m.polygon_seconds, before.polygon_seconds);
  // A zero measurement-less-overhead never makes polygons free.
  EXPECT_TRUE(CalibrateFrameCost(&m, 3, SppKernel::kConstant, false, s, 1e-12));
  EXPECT_GT(m.polygon_seconds[0][0], 0);
}

}  // namespace
}  // namespace lf
