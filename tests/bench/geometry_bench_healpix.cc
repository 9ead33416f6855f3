// HEALPix nested vec2pix on the same points, at an nside with a cell count
// close to the 2SP level's (nside = 2^(L+1): 48 * 4^L cells vs 60 * 4^L).
#include <benchmark/benchmark.h>
#include <healpix_base.h>

#include "tests/bench/bench_points.h"

namespace {

// vec2pix over `pts` in order (wrapping), one point an iteration.
void HealpixBench(benchmark::State& state, const std::vector<std::array<double, 3>>& pts) {
  const int level = static_cast<int>(state.range(0));
  T_Healpix_Base<int64> hb(int64(1) << (level + 1), NEST, SET_NSIDE);
  size_t i = 0;
  for (auto _ : state) {
    const auto& p = pts[i];
    benchmark::DoNotOptimize(hb.vec2pix(vec3(p[0], p[1], p[2])));
    i = (i + 1) & (pts.size() - 1);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["ns_per_point"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["cells"] = static_cast<double>(hb.Npix());
}

void BM_HealpixNestVec2pix(benchmark::State& state) { HealpixBench(state, lf::bench::BenchPoints()); }
BENCHMARK(BM_HealpixNestVec2pix)->Arg(3)->Arg(5)->Arg(6)->Arg(9);

// The same on the coherent walk (BM_LocateCoherent2sp's points).
void BM_HealpixNestVec2pixCoherent(benchmark::State& state) { HealpixBench(state, lf::bench::BenchWalk()); }
BENCHMARK(BM_HealpixNestVec2pixCoherent)->Arg(6);

}  // namespace
