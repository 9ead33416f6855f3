// SPP acquisition: the pencil images as rendered (common/acquire/build_spp.h,
// AcquireSppLayer): one ray per texel is the texel-centre render, K x K rays
// are deterministic across thread counts, and a texel straddling a silhouette
// gets a fractional coverage, the box-filtered colour and the foreground's depth.
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "common/render/image.h"
#include "tests/model/spp_test_util.h"

namespace lf {
namespace {

using namespace testing;  // the SPP test helpers (tests/model/spp_test_util.h)

// Every decoded pencil of a K = 1 build is the one-ray-per-texel-centre render
// (the images the builder produced before anti-aliasing existed): colour and
// stencil exactly, depth to the 16-bit depth coding.
TEST(SppAcquire, OneSamplePerTexelIsTheTexelCentreRender) {
  const Tracer& tracer = testing::SceneTracer("spheres");
  SppBuildOptions o = Tiny(1, 24);
  o.texel_samples = 1;
  auto r = MustBuild("spheres", o);
  EXPECT_FALSE(r.report.contains("texel_samples"));  // the K = 1 header is unchanged
  model::SppModel m = MustLoad(r.file);
  ASSERT_EQ(m.pencil_count(), 80u);
  size_t covered = 0;
  for (const model::SppPencil& p : m.pencils()) {
    const model::SppFrame& f = p.frame;
    const model::SppLayer& l = p.layers.at(0);
    for (uint32_t j = 0; j < f.height; ++j)
      for (uint32_t i = 0; i < f.width; ++i) {
        const size_t k = static_cast<size_t>(j) * f.width + i;
        double s = f.s0 + (i + 0.5) * f.texel, t = f.t0 + (j + 0.5) * f.texel;
        Ray ray{s * f.axis_s + t * f.axis_t + l.z_start * f.dir, -f.dir, 0, l.z_start + 1.001};
        float hit = 0;
        Radiance c = tracer.Trace(ray, &hit);
        const bool h = std::isfinite(hit);
        ASSERT_EQ(l.stencil[k], h ? 1 : 0) << "pencil " << p.id.id() << " texel " << k;
        if (!h) continue;
        ++covered;
        ASSERT_EQ(l.rgb[3 * k], LinearToSrgb8(c.r)) << "pencil " << p.id.id() << " texel " << k;
        ASSERT_EQ(l.rgb[3 * k + 1], LinearToSrgb8(c.g));
        ASSERT_EQ(l.rgb[3 * k + 2], LinearToSrgb8(c.b));
        ASSERT_NEAR(l.depth[k], l.z_start - hit, 4e-5);  // range <= 2 over 65535 steps
      }
  }
  EXPECT_GT(covered, 1000u);
}

TEST(SppAcquire, AntiAliasedBuildIsDeterministicAcrossThreadCounts) {
  SppBuildOptions o = Tiny(1, 20);
  o.texel_samples = 2;
  auto a = testing::MustBuildSameAcrossThreads("spheres", o, 1, 3);
  EXPECT_EQ(a.report["texel_samples"], 2);
  o.texel_samples = 1;
  EXPECT_NE(MustBuild("spheres", o).file, a.file);
}

TEST(SppAcquire, TexelSamplesAreValidated) {
  SppBuildOptions o = Tiny();
  for (int k : {0, -1, kSppMaxTexelSamples + 1}) {
    o.texel_samples = k;
    Status s = ValidateSppOptions(o);
    EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << k;
    EXPECT_NE(s.ToString().find("--texel-samples"), std::string::npos) << s.ToString();
  }
}

// Two squares facing +z, seen along -z: a red one in front (z = 0.4, x up to
// 0.13) over a blue one behind (z = -0.4, x up to 0.43), black background,
// one unshadowed light along +z (flat colours). Texels of 0.1 from -0.6:
// texel column 7 (x 0.1..0.2) has the front edge at a third of it, column 10
// (x 0.4..0.5) the back square's edge at a third (K = 3) or a half (K = 2).
class SilhouetteScene : public ::testing::Test {
 protected:
  static constexpr double kFront = 0.4, kBack = -0.4;
  static void SetUpTestSuite() {
    Scene s;
    s.name = "two-squares";
    s.source = "builtin";
    auto square = [&](double x1, double z, uint32_t material) {
      uint32_t b = static_cast<uint32_t>(s.positions.size());
      s.positions.insert(s.positions.end(), {{-0.5, -0.5, z}, {x1, -0.5, z}, {x1, 0.5, z}, {-0.5, 0.5, z}});
      s.triangles.push_back({b, b + 1, b + 2});
      s.triangles.push_back({b, b + 2, b + 3});
      s.triangle_material.insert(s.triangle_material.end(), {material, material});
    };
    square(0.13, kFront, 0);
    square(0.43, kBack, 1);
    Material red, blue;
    red.diffuse = {0.8f, 0.0f, 0.0f};
    blue.diffuse = {0.0f, 0.0f, 0.8f};
    s.materials = {red, blue};
    Light light;
    light.vector = {0, 0, 1};
    light.casts_shadows = false;
    s.lights = {light};
    s.background = {0, 0, 0};
    auto t = Tracer::Create(std::move(s));
    ASSERT_TRUE(t.ok()) << t.status().ToString();
    tracer_ = std::move(t).value().release();
  }
  static void TearDownTestSuite() {
    delete tracer_;
    tracer_ = nullptr;
  }
  static SppAcquiredLayer Acquire(int k) {
    model::SppFrame f;
    f.dir = {0, 0, 1};
    f.axis_s = {1, 0, 0};
    f.axis_t = {0, 1, 0};
    f.s0 = f.t0 = -0.6;
    f.texel = 0.1;
    f.width = f.height = 12;
    return AcquireSppLayer(*tracer_, f, 1.001, k);
  }
  static size_t At(int i, int j) { return static_cast<size_t>(j) * 12 + i; }
  static glm::vec3 Linear(const SppAcquiredLayer& a, size_t k) {
    return {SrgbToLinear(a.rgb[3 * k] / 255.0f), SrgbToLinear(a.rgb[3 * k + 1] / 255.0f),
            SrgbToLinear(a.rgb[3 * k + 2] / 255.0f)};
  }
  static inline Tracer* tracer_ = nullptr;
};

TEST_F(SilhouetteScene, EdgeAgainstTheBackgroundHasFractionalCoverage) {
  SppAcquiredLayer a3 = Acquire(3), a2 = Acquire(2);
  const size_t edge = At(10, 6), inside = At(9, 6), outside = At(11, 6);
  EXPECT_FLOAT_EQ(a3.coverage[inside], 1.0f);
  EXPECT_FLOAT_EQ(a3.coverage[outside], 0.0f);
  // A third of the 3 x 3 rays hit: strictly between 0 and 1, below one half, so not covered.
  EXPECT_GT(a3.coverage[edge], 0.0f);
  EXPECT_LT(a3.coverage[edge], 1.0f);
  EXPECT_NEAR(a3.coverage[edge], 1.0 / 3.0, 1e-6);
  EXPECT_EQ(a3.stencil[edge], 0);
  EXPECT_EQ(a3.rgb[3 * edge + 2], 0);
  EXPECT_FALSE(std::isfinite(a3.z[edge]));
  // Half of the 2 x 2 rays: covered, at half the inside colour (the other half is the black background).
  EXPECT_FLOAT_EQ(a2.coverage[edge], 0.5f);
  ASSERT_EQ(a2.stencil[edge], 1);
  glm::vec3 in = Linear(a2, inside), e = Linear(a2, edge);
  ASSERT_GT(in.b, 0.2f);
  EXPECT_NEAR(e.b, 0.5f * in.b, 0.02f * in.b);
  EXPECT_NEAR(a2.z[edge], kBack, 1e-6);
  // One ray per texel: the centre (x 0.45) misses.
  SppAcquiredLayer a1 = Acquire(1);
  EXPECT_EQ(a1.stencil[edge], 0);
  EXPECT_EQ(a1.stencil[inside], 1);
}

TEST_F(SilhouetteScene, EdgeOverAFarSurfaceTakesTheNearDepth) {
  for (int k : {2, 3}) {
    SppAcquiredLayer a = Acquire(k);
    const size_t edge = At(7, 6);  // front square over the first 0.03 of 0.1
    EXPECT_FLOAT_EQ(a.coverage[edge], 1.0f) << k;
    ASSERT_EQ(a.stencil[edge], 1) << k;
    // The mean over all hits would be 0.4 / 3 - 0.8 / 3 = -0.13 (K = 3): a phantom surface.
    EXPECT_NEAR(a.z[edge], kFront, 1e-6) << k;
    EXPECT_NEAR(a.z[At(6, 6)], kFront, 1e-6) << k;
    EXPECT_NEAR(a.z[At(8, 6)], kBack, 1e-6) << k;
    // The colour mixes both surfaces: 1 of k columns red, the rest blue.
    glm::vec3 e = Linear(a, edge), red = Linear(a, At(6, 6)), blue = Linear(a, At(8, 6));
    EXPECT_NEAR(e.r, red.r / k, 0.03f * red.r) << k;
    EXPECT_NEAR(e.b, blue.b * (k - 1) / k, 0.03f * blue.b) << k;
  }
}

}  // namespace
}  // namespace lf
