#include "common/geometry/patch_map.h"

#include <algorithm>
#include <atomic>
#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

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

// PackedColour of ids[0..n).
void PackedColours(const PatchId* ids, int n, uint32_t* out);

#if defined(__x86_64__)
// GCC 12's AVX-512 headers trip -Wmaybe-uninitialized on their own
// _mm512_undefined_* (as in locator.cc).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// The same 8 ids at a time: the 64-bit multiplies of splitmix64 (AVX-512DQ),
// then each channel's f * 207 / 0xFFFF as (f * 207 * 0x80008001) >> 47, the
// compiler's exact division by 0xFFFF for 32-bit operands (f * 207 < 2^24).
[[gnu::target("avx512f,avx512dq")]] void PackedColoursAvx512(const PatchId* ids, int n, uint32_t* out) {
  static_assert(sizeof(PatchId) == 8);
  const __m512i c0 = _mm512_set1_epi64(static_cast<int64_t>(0x9E3779B97F4A7C15ull));
  const __m512i c1 = _mm512_set1_epi64(static_cast<int64_t>(0xBF58476D1CE4E5B9ull));
  const __m512i c2 = _mm512_set1_epi64(static_cast<int64_t>(0x94D049BB133111EBull));
  const __m512i low16 = _mm512_set1_epi64(0xFFFF), k207 = _mm512_set1_epi64(207);
  const __m512i magic = _mm512_set1_epi64(0x80008001), k48 = _mm512_set1_epi64(48);
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    __m512i z = _mm512_add_epi64(_mm512_loadu_si512(ids + i), c0);
    z = _mm512_mullo_epi64(_mm512_xor_si512(z, _mm512_srli_epi64(z, 30)), c1);
    z = _mm512_mullo_epi64(_mm512_xor_si512(z, _mm512_srli_epi64(z, 27)), c2);
    z = _mm512_xor_si512(z, _mm512_srli_epi64(z, 31));
    __m512i rgb = _mm512_setzero_si512();
    for (int c = 0; c < 3; ++c) {
      const __m512i f = _mm512_and_si512(_mm512_srl_epi64(z, _mm_cvtsi32_si128(16 * c)), low16);
      const __m512i q = _mm512_srli_epi64(_mm512_mul_epu32(_mm512_mul_epu32(f, k207), magic), 47);
      rgb = _mm512_or_si512(rgb, _mm512_sll_epi64(_mm512_add_epi64(q, k48), _mm_cvtsi32_si128(8 * c)));
    }
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + i), _mm512_cvtepi64_epi32(rgb));
  }
  for (; i < n; ++i) out[i] = PackedColour(ids[i]);
}
#pragma GCC diagnostic pop
#endif

void PackedColours(const PatchId* ids, int n, uint32_t* out) {
#if defined(__x86_64__)
  static const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
  if (avx512) return PackedColoursAvx512(ids, n, out);
#endif
  for (int i = 0; i < n; ++i) out[i] = PackedColour(ids[i]);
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
    uint32_t colours[kBuf];
    auto flush = [&] {
      loc.LocateBatch(pts, count, level, ids);
      PackedColours(ids, count, colours);
      for (int i = 0; i < count; ++i)
        if (!ids[i].is_none()) StoreColour(colours[i], rgb + 3 * static_cast<size_t>(where[i]));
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
