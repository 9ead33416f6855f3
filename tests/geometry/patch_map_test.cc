// The patch map (entry-only raster + LocateBatch per row, or LocateWithHint
// with the hint carried from pixel to pixel) equals a map made with a fresh Locate per pixel, exactly;
// and RunEntry equals Run's entries bit for bit.
#include "common/geometry/patch_map.h"

#include <vector>

#include <gtest/gtest.h>

#include "tests/geometry/static_locator.h"

namespace lf::geometry {
namespace {

const Locator& MapLoc(Generator g) { return StaticLocator<8>(g); }

Camera Cam(glm::dvec3 eye, double fov, int w, int h, glm::dvec3 target = {0, 0, 0}) {
  return Camera::LookAt(eye, target, Camera{}.up, fov, w, h);
}

// Reference: Run's entry points, a fresh Locate for every pixel (no hint).
RasterStats PerPixelLocateMap(const Locator& loc, int level, const Camera& cam, uint8_t* rgb) {
  for (int i = 0; i < cam.width * cam.height; ++i)
    for (int c = 0; c < 3; ++c) rgb[3 * i + c] = kPatchMapBackground[c];
  return SphereRaster(cam).Run([&](int x, int y, const SphereHit& hit) {
    PatchId id = loc.Locate(hit.entry, level);
    if (!id.is_none()) PatchColour(id, rgb + 3 * (static_cast<size_t>(y) * cam.width + x));
  });
}

// RunEntry (row chunks, AVX-512 or scalar kernel) against Run, bit for bit:
// far and close eyes, an eye inside (every pixel, entries behind it), on the
// sphere, grazing views of the limb, and rows wider than a chunk (512).
TEST(PatchMap, RunEntryEqualsRun) {
  struct View {
    glm::dvec3 eye;
    double fov;
    int w, h;
    glm::dvec3 target = {0, 0, 0};
  };
  const View views[] = {{{0, 0.4, 2.6}, 50, 120, 90},      {{0.3, -0.2, 0.5}, 50, 120, 90},
                        {{1.0, 0, 0}, 50, 120, 90},        {{0, 0, 0}, 100, 1300, 23, {0.3, 1, 0}},
                        {{0, 0.2, 1.7}, 140, 1100, 41},    {{0, 0, 40}, 0.5, 333, 77, {0.999, 0, 0}},
                        {{0, 1e-9, -1.0}, 120, 257, 65}};
  for (bool avx512 : {true, false}) {
    SphereRaster::UseAvx512Entries(avx512);
    for (const View& v : views) {
      SphereRaster r(Cam(v.eye, v.fov, v.w, v.h, v.target));
      std::vector<glm::dvec3> a, b;
      std::vector<int> pa, pb;
      RasterStats s1 =
          r.Run([&](int x, int y, const SphereHit& hit) { a.push_back(hit.entry); pa.push_back(y * 10000 + x); });
      RasterStats s2 = r.RunEntry([&](int x, int y, const glm::dvec3& e) { b.push_back(e); pb.push_back(y * 10000 + x); });
      EXPECT_EQ(s1.pixels_hit, s2.pixels_hit);
      EXPECT_EQ(s1.pixels_tested, s2.pixels_tested);
      EXPECT_EQ(s1.rows_visited, s2.rows_visited);
      ASSERT_EQ(pa, pb) << "avx512 " << avx512 << " eye " << v.eye.z;
      ASSERT_EQ(a.size(), b.size());
      for (size_t i = 0; i < a.size(); ++i)  // bit-identical
        ASSERT_TRUE(a[i].x == b[i].x && a[i].y == b[i].y && a[i].z == b[i].z)
            << "avx512 " << avx512 << " eye " << v.eye.z << " hit " << i;
      EXPECT_GT(a.size(), 0u);
    }
  }
  SphereRaster::UseAvx512Entries(true);
}

// The vector colour hash (patch_map.cc) divides f * 207 by 0xFFFF as a
// multiply and shift: equal for every 16-bit field f. The map tests compare
// its colours with PatchColour's pixel by pixel.
TEST(PatchMap, ColourDivisionByMultiplyShift) {
  for (uint64_t f = 0; f <= 0xFFFF; ++f) ASSERT_EQ(f * 207 / 0xFFFF, (f * 207 * 0x80008001ull) >> 47) << f;
}

TEST(PatchMap, HintedMapEqualsFreshLocatePerPixel) {
  struct View {
    glm::dvec3 eye;
    double fov;
    glm::dvec3 target = {0, 0, 0};
  };
  // Far eye (the benchmark view), a close eye (limb-heavy), an eye exactly on
  // the sphere, eyes inside (every pixel hits; entry behind the eye), one just
  // outside the sphere, and eyes on axes / through top-face vertices.
  const View views[] = {{{0, 0.4, 2.6}, 50},   {{0.1, -0.3, 1.3}, 80},       {{0, 0, 1}, 90},
                        {{0.2, 0.1, -0.3}, 100}, {{0, 0, 0}, 60, {1, 0.2, 0.1}},             {{0, 1.0 + 1e-9, 0}, 120, {0.3, 0, 0.2}},
                        {{5, 5, 5}, 20},         {{0, 0.5257311121191336, 0.85065080835204}, 70}};
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    for (int level : {0, 3, 6}) {
      for (const View& v : views) {
        Camera cam = Cam(v.eye, v.fov, 97, 83, v.target);
        std::vector<uint8_t> fast(3 * 97 * 83), ref(3 * 97 * 83);
        RasterStats a = RenderPatchMap(MapLoc(g), level, cam, fast.data(), 1);
        RasterStats b = PerPixelLocateMap(MapLoc(g), level, cam, ref.data());
        EXPECT_EQ(a.pixels_hit, b.pixels_hit);
        for (size_t i = 0; i < fast.size(); i += 3) {
          ASSERT_TRUE(fast[i] == ref[i] && fast[i + 1] == ref[i + 1] && fast[i + 2] == ref[i + 2])
              << GeneratorName(g) << " level " << level << " eye " << v.eye.x << "," << v.eye.y << "," << v.eye.z
              << " pixel " << i / 3;
        }
        // Threads split the rows; the result must not change.
        std::vector<uint8_t> par(fast.size());
        RenderPatchMap(MapLoc(g), level, cam, par.data(), 0);
        EXPECT_EQ(par, fast);
        // One LocateWithHint a pixel instead of batched rows: the same image.
        std::vector<uint8_t> hinted(fast.size());
        RasterStats c = RenderPatchMap(MapLoc(g), level, cam, hinted.data(), 1, /*batched=*/false);
        EXPECT_EQ(c.pixels_hit, a.pixels_hit);
        EXPECT_EQ(hinted, fast);
      }
    }
  }
}

TEST(PatchMap, HintedMapEqualsFreshLocateAtFullSizeAndDeeper) {
  Camera cam = Cam({0, 0.4, 2.6}, 50, 300, 300);
  for (int level : {6, 8}) {
    std::vector<uint8_t> fast(3 * 300 * 300), ref(3 * 300 * 300);
    RasterStats a = RenderPatchMap(MapLoc(Generator::k2SP), level, cam, fast.data(), 1);
    PerPixelLocateMap(MapLoc(Generator::k2SP), level, cam, ref.data());
    EXPECT_GT(a.pixels_hit, 50000);
    EXPECT_EQ(fast, ref) << "level " << level;
  }
}

}  // namespace
}  // namespace lf::geometry
