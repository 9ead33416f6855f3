// Point -> patch (fast vs brute force) and the patch-map raster.
//   build/tests/bench/geometry_bench --benchmark_counters_tabular=true
// ns_per_point = the time of one Locate; the HEALPix and S2 rows of the same
// run are in geometry_bench_healpix.cc / geometry_bench_s2.cc.
#include <benchmark/benchmark.h>

#include <atomic>
#include <memory>
#include <vector>

#include "common/geometry/locator.h"
#include "common/geometry/patch_map.h"
#include "common/util/parallel.h"
#include "tests/bench/bench_points.h"
#include "tests/geometry/static_locator.h"

namespace lf::geometry {
namespace {

const Locator& Loc(Generator g) { return StaticLocator<9>(g); }

std::vector<glm::dvec3> ToDvec3(const std::vector<std::array<double, 3>>& pts) {
  std::vector<glm::dvec3> out;
  out.reserve(pts.size());
  for (auto& p : pts) out.push_back({p[0], p[1], p[2]});
  return out;
}

const std::vector<glm::dvec3>& Points() {
  static const std::vector<glm::dvec3> v = ToDvec3(bench::BenchPoints());
  return v;
}

template <bool kBrute>
void BM_Locate(benchmark::State& state, Generator g) {
  const int level = static_cast<int>(state.range(0));
  const Locator& loc = Loc(g);
  const auto& pts = Points();
  size_t i = 0;
  for (auto _ : state) {
    PatchId id = kBrute ? loc.LocateBruteForce(pts[i], level) : loc.Locate(pts[i], level);
    benchmark::DoNotOptimize(id);
    i = (i + 1) & (pts.size() - 1);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["ns_per_point"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["cells"] = static_cast<double>(PatchCount(g, level));
}

void BM_Locate2sp(benchmark::State& s) { BM_Locate<false>(s, Generator::k2SP); }
void BM_LocateBrute2sp(benchmark::State& s) { BM_Locate<true>(s, Generator::k2SP); }
void BM_LocateSpp(benchmark::State& s) { BM_Locate<false>(s, Generator::kSPP); }
BENCHMARK(BM_Locate2sp)->Arg(3)->Arg(5)->Arg(6)->Arg(9);
BENCHMARK(BM_LocateBrute2sp)->Arg(3)->Arg(5)->Arg(6)->Arg(9);
BENCHMARK(BM_LocateSpp)->Arg(3)->Arg(5)->Arg(6)->Arg(9);

const std::vector<glm::dvec3>& Walk() {
  static const std::vector<glm::dvec3> v = ToDvec3(bench::BenchWalk());
  return v;
}

// Coherent queries: points along a slow random walk, with the hint.
void BM_LocateCoherent2sp(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  const Locator& loc = Loc(Generator::k2SP);
  const auto& walk = Walk();
  Locator::Hint hint;
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(loc.LocateWithHint(walk[i], level, &hint));
    i = (i + 1) & (walk.size() - 1);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["ns_per_point"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_LocateCoherent2sp)->Arg(6);

// Batched location: rows of 256 points per call, random (Points()) or
// coherent (Walk()); args: level, kernel (0 auto = AVX-512 where the CPU
// has it, 1 scalar, 2 AVX2); the counter `kernel` is the one that ran (0
// scalar, 2 AVX2, 3 AVX-512).
void BatchBench(benchmark::State& state, Generator g, const std::vector<glm::dvec3>& pts) {
  const int level = static_cast<int>(state.range(0));
  const auto path = state.range(1) == 1   ? Locator::BatchPath::kScalar
                    : state.range(1) == 2 ? Locator::BatchPath::kAvx2
                                          : Locator::BatchPath::kAuto;
  const Locator& loc = Loc(g);
  constexpr size_t kRow = 256;
  std::vector<PatchId> out(kRow);
  size_t i = 0;
  for (auto _ : state) {
    loc.LocateBatch(&pts[i], kRow, level, out.data(), path);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    i = (i + kRow) & (pts.size() - 1);
  }
  state.SetItemsProcessed(state.iterations() * kRow);
  state.counters["ns_per_point"] = benchmark::Counter(static_cast<double>(state.iterations() * kRow),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  const auto ran = Locator::ResolveBatchPath(path);
  state.counters["kernel"] = ran == Locator::BatchPath::kScalar ? 0 : ran == Locator::BatchPath::kAvx2 ? 2 : 3;
}
void BM_LocateBatch2sp(benchmark::State& s) { BatchBench(s, Generator::k2SP, Points()); }
void BM_LocateBatchSpp(benchmark::State& s) { BatchBench(s, Generator::kSPP, Points()); }
void BM_LocateBatchCoherent2sp(benchmark::State& s) { BatchBench(s, Generator::k2SP, Walk()); }
BENCHMARK(BM_LocateBatch2sp)->ArgsProduct({{3, 5, 6, 9}, {0, 1, 2}});
BENCHMARK(BM_LocateBatchSpp)->ArgsProduct({{6}, {0, 1, 2}});
BENCHMARK(BM_LocateBatchCoherent2sp)->ArgsProduct({{6}, {0, 1, 2}});

// The 300x300 patch map at level 6, the sphere filling the view; args:
// threads (0 = all), path (0 = batched rows, 1 = one LocateWithHint a pixel).
void BM_PatchMap300(benchmark::State& state) {
  const int threads = state.range(0) == 0 ? ThreadCount() : static_cast<int>(state.range(0));
  const bool batched = state.range(1) == 0;
  const int level = 6;
  const Locator& loc = Loc(Generator::k2SP);
  Camera cam;
  cam.eye = {0, 0.4, 2.6};
  cam.fov_y_deg = 50;
  cam.width = cam.height = 300;
  std::vector<uint8_t> rgb(3 * 300 * 300);
  int64_t hits = 0;
  for (auto _ : state) {
    RasterStats st = RenderPatchMap(loc, level, cam, rgb.data(), threads, batched);
    hits = st.pixels_hit;
    benchmark::ClobberMemory();
  }
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["threads"] = threads;
  state.counters["pixels_hit"] = static_cast<double>(hits);
}
BENCHMARK(BM_PatchMap300)->ArgsProduct({{1, 0}, {0, 1}})->UseRealTime()->Unit(benchmark::kMicrosecond);

// The fixed cost of one parallel loop on 2 threads (2 tiny blocks): the
// worker pool's wake-up (arg 0) against a thread start per loop (arg 1).
void BM_ParallelForOverhead(benchmark::State& state) {
  SetParallelUsePool(state.range(0) == 0);
  std::atomic<int64_t> sum{0};
  for (auto _ : state) ParallelFor(2, 2, [&](int64_t i) { sum += i; }, 1);
  SetParallelUsePool(true);
  benchmark::DoNotOptimize(sum.load());
  state.counters["pool"] = state.range(0) == 0;
}
// Building a Locator (its tables) for queries up to level N: what a 2SP
// renderer's set-up costs when it builds its own (render_2sp.h).
void BM_LocatorBuild2sp(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  for (auto _ : state) {
    Locator loc(Generator::k2SP, level);
    benchmark::DoNotOptimize(&loc);
  }
}
BENCHMARK(BM_LocatorBuild2sp)->DenseRange(0, 4)->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK(BM_ParallelForOverhead)->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace lf::geometry
