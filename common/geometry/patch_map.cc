#include "common/geometry/patch_map.h"

#include <algorithm>
#include <atomic>
#include <cstring>

#include "common/util/parallel.h"

namespace lf::geometry {

void PatchColour(PatchId id, uint8_t rgb[3]) {
  uint64_t z = id.id() + 0x9E3779B97F4A7C15ull;  // splitmix64
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  for (int c = 0; c < 3; ++c) rgb[c] = static_cast<uint8_t>(48 + ((z >> (16 * c)) & 0xFFFF) * 207 / 0xFFFF);
}

RasterStats RenderPatchMap(const Locator& loc, int level, const Camera& cam, uint8_t* rgb, int threads,
                           bool batched) {
  const int w = cam.width, h = cam.height;
  for (int i = 0; i < w * h; ++i) std::memcpy(rgb + 3 * i, kPatchMapBackground, 3);
  SphereRaster raster(cam);
  auto rows = [&](int y0, int y1) {
    if (!batched) {
      Locator::Hint hint;
      return raster.RunEntry(
          [&](int x, int y, const glm::dvec3& entry) {
            PatchId id = loc.LocateWithHint(entry, level, &hint);
            if (!id.is_none()) PatchColour(id, rgb + 3 * (static_cast<size_t>(y) * w + x));
          },
          y0, y1);
    }
    // The entry points of one row, located together; flushed when the row
    // changes or the buffer fills.
    constexpr int kRow = 512;
    glm::dvec3 pts[kRow];
    PatchId ids[kRow];
    int row_y = -1, count = 0;
    int xs[kRow];
    // Neighbouring pixels often share a patch: its colour is hashed once.
    PatchId last = PatchId::None();
    uint8_t last_rgb[3] = {0, 0, 0};
    auto flush = [&] {
      loc.LocateBatch(pts, count, level, ids);
      uint8_t* line = rgb + 3 * static_cast<size_t>(row_y) * w;
      for (int i = 0; i < count; ++i) {
        if (ids[i].is_none()) continue;
        if (ids[i] != last) {
          PatchColour(ids[i], last_rgb);
          last = ids[i];
        }
        std::memcpy(line + 3 * xs[i], last_rgb, 3);
      }
      count = 0;
    };
    RasterStats st = raster.RunEntry(
        [&](int x, int y, const glm::dvec3& entry) {
          if ((y != row_y || count == kRow) && count > 0) flush();
          row_y = y;
          xs[count] = x;
          pts[count++] = entry;
        },
        y0, y1);
    if (count > 0) flush();
    return st;
  };
  if (threads == 1) return rows(0, h);
  std::atomic<int64_t> tested{0}, hits{0}, visited{0};
  ParallelForBlocks(h, 8, threads, [&](int64_t b, int64_t e) {
    RasterStats s = rows(static_cast<int>(b), static_cast<int>(e));
    tested += s.pixels_tested;
    hits += s.pixels_hit;
    visited += s.rows_visited;
  });
  RasterStats st;
  st.pixels_tested = tested;
  st.pixels_hit = hits;
  st.rows_visited = visited;
  return st;
}

}  // namespace lf::geometry
