// 2SP chunk decode speed, chunk coding 1 (plain bytes + zstd) against coding 2
// (rANS streams) and 3 (context-coded streams), side by side on the same model:
// the model file named by LF_2SP_BENCH_MODEL is re-coded in memory into each coding (zstd 19, as
// lfbuild writes), then each benchmark decodes the first k levels (container
// CRC + zstd + payload -> nodes, DecodeTwoSphere(reader, k)). The cost of level
// L is the difference of k = L + 1 and k = L.
//
//   LF_2SP_BENCH_MODEL=wuson-l4.lfm build/tests/bench/two_sphere_decode_bench
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "common/codec/model_file.h"
#include "common/model/two_sphere.h"

namespace lf {
namespace {

struct Coded {
  std::vector<uint8_t> bytes;
  int levels = 0;
};

void BM_Decode(benchmark::State& state, const Coded* file) {
  auto r = codec::ModelReader::FromBytes(file->bytes, "bench.lfm");
  if (!r.ok()) {
    state.SkipWithError(r.status().ToString().c_str());
    return;
  }
  const int k = static_cast<int>(state.range(0));
  uint64_t nodes = 0, stored = 0;
  for (const auto& c : r->chunks())
    if (static_cast<int>(c.level) < k) stored += c.stored_size;
  for (auto _ : state) {
    auto m = model::DecodeTwoSphere(*r, k);
    if (!m.ok()) {
      state.SkipWithError(m.status().ToString().c_str());
      return;
    }
    nodes = m->node_count();
    benchmark::DoNotOptimize(m->levels.back().rgb.data());
  }
  state.counters["nodes"] = static_cast<double>(nodes);
  state.counters["stored_bytes"] = static_cast<double>(stored);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * nodes));
}

int Register() {
  const char* path = std::getenv("LF_2SP_BENCH_MODEL");
  if (!path) {
    std::fprintf(stderr, "two_sphere_decode_bench: set LF_2SP_BENCH_MODEL to a 2SP model file\n");
    return 0;
  }
  auto r = codec::ModelReader::Open(path);
  if (!r.ok()) {
    std::fprintf(stderr, "two_sphere_decode_bench: %s\n", r.status().ToString().c_str());
    return 0;
  }
  for (uint32_t coding : {model::kTwoSphereFormatPlain, model::kTwoSphereFormatStreams, model::kTwoSphereFormatContext}) {
    auto bytes = model::RecodeTwoSphereFile(*r, coding, 19);
    if (!bytes.ok()) {
      std::fprintf(stderr, "two_sphere_decode_bench: %s\n", bytes.status().ToString().c_str());
      return 0;
    }
    auto* f = new Coded{std::move(bytes).value(), 0};  // lives for the process
    for (const auto& c : r->chunks()) f->levels = std::max<int>(f->levels, c.level + 1);
    auto* b = benchmark::RegisterBenchmark(("BM_Decode/coding" + std::to_string(coding)).c_str(), BM_Decode, f);
    b->DenseRange(1, f->levels)->Unit(benchmark::kMillisecond)->UseRealTime();
    std::fprintf(stderr, "coding %u: %zu bytes\n", coding, f->bytes.size());
  }
  return 0;
}
const int kRegistered = Register();

}  // namespace
}  // namespace lf
