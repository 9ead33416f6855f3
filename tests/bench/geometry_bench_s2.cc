// S2: S2CellId from a point, then its ancestor at level L + 2 (6 * 4^(L+2) =
// 96 * 4^L cells, the closest S2 level to the 2SP's 60 * 4^L).
#include <benchmark/benchmark.h>
#include <s2/s2cell_id.h>
#include <s2/s2point.h>

#include "tests/bench/bench_points.h"

namespace {

void BM_S2CellIdFromPoint(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0)) + 2;
  const auto& pts = lf::bench::BenchPoints();
  size_t i = 0;
  for (auto _ : state) {
    const auto& p = pts[i];
    benchmark::DoNotOptimize(S2CellId(S2Point(p[0], p[1], p[2])).parent(level).id());
    i = (i + 1) & (pts.size() - 1);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["ns_per_point"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["cells"] = 6.0 * static_cast<double>(1ull << (2 * level));
}
BENCHMARK(BM_S2CellIdFromPoint)->Arg(3)->Arg(5)->Arg(6)->Arg(9);

}  // namespace
