#include "common/geometry/patch_map.h"

#include <algorithm>
#include <atomic>
#include <cstring>

#include "common/util/parallel.h"

namespace lf::geometry {

namespace {

// PatchColour's three channels in bits 0..23 (computed in registers: the
// map's loop stores them without a round trip through memory).
inline uint32_t PackedColour(PatchId id) {
  uint64_t z = id.id() + 0x9E3779B97F4A7C15ull;  // splitmix64
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  uint32_t rgb = 0;
  for (int c = 0; c < 3; ++c) rgb |= static_cast<uint32_t>(48 + ((z >> (16 * c)) & 0xFFFF) * 207 / 0xFFFF) << (8 * c);
  return rgb;
}

inline void StoreColour(uint32_t rgb, uint8_t* px) {
  px[0] = static_cast<uint8_t>(rgb);
  px[1] = static_cast<uint8_t>(rgb >> 8);
  px[2] = static_cast<uint8_t>(rgb >> 16);
}

}  // namespace

void PatchColour(PatchId id, uint8_t rgb[3]) { StoreColour(PackedColour(id), rgb); }

RasterStats RenderPatchMap(const Locator& loc, int level, const Camera& cam, uint8_t* rgb, int threads,
                           bool batched) {
  const int w = cam.width, h = cam.height;
  for (int i = 0; i < w; ++i) std::memcpy(rgb + 3 * i, kPatchMapBackground, 3);
  for (int y = 1; y < h; ++y) std::memcpy(rgb + 3 * static_cast<size_t>(y) * w, rgb, 3 * static_cast<size_t>(w));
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
    // The entry points of row chunks (SphereRaster::RunEntryChunks), gathered
    // into full AVX-512 blocks (4 x 256) and located together.
    constexpr int kBuf = 1024;
    glm::dvec3 pts[kBuf];
    uint32_t where[kBuf];  // pixel index y * w + x
    PatchId ids[kBuf];
    int count = 0;
    // Neighbouring pixels often share a patch: its colour is hashed once.
    PatchId last = PatchId::None();
    uint32_t last_rgb = 0;
    auto flush = [&] {
      loc.LocateBatch(pts, count, level, ids);
      for (int i = 0; i < count; ++i) {
        if (ids[i].is_none()) continue;
        if (ids[i] != last) {
          last_rgb = PackedColour(ids[i]);
          last = ids[i];
        }
        StoreColour(last_rgb, rgb + 3 * static_cast<size_t>(where[i]));
      }
      count = 0;
    };
    RasterStats st = raster.RunEntryChunks(
        [&](const SphereRaster::EntryChunk& c) {
          for (int i = 0; i < c.count;) {
            const int m = std::min(c.count - i, kBuf - count);
            std::memcpy(pts + count, c.entry + i, sizeof(glm::dvec3) * m);
            for (int j = 0; j < m; ++j) where[count + j] = static_cast<uint32_t>(c.y * w + c.x[i + j]);
            count += m;
            i += m;
            if (count == kBuf) flush();
          }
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
