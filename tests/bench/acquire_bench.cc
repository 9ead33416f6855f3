// Ray throughput of the Embree tracer (common/acquire/tracer.h) and the ground
// truth renderer. Rays: lines between two uniform random points of the unit
// sphere (the 2SP builder's rays), seeded.
//   build/tests/bench/acquire_bench --benchmark_format=json
#include <cmath>
#include <map>
#include <mutex>
#include <memory>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"

namespace lf {
namespace {

const char* kWuson = "/usr/share/assimp/models/PLY/Wuson.ply";

const Tracer& GetTracer(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Tracer>> cache;
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  auto& t = cache[name];
  if (!t) {
    auto s = LoadScene(name);
    if (!s.ok()) std::abort();
    auto tr = Tracer::Create(std::move(s).value());
    if (!tr.ok()) std::abort();
    t = std::move(tr).value();
  }
  return *t;
}

std::vector<Ray> SphereLines(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  auto point = [&] {
    glm::dvec3 p(g(rng), g(rng), g(rng));
    return glm::normalize(p);
  };
  std::vector<Ray> rays(n);
  for (auto& r : rays) {
    glm::dvec3 a = point(), b = point();
    r.origin = a;
    r.direction = b - a;
    r.tnear = 0;
    r.tfar = glm::length(b - a);
  }
  return rays;
}

const std::vector<Ray>& Lines() {
  static const std::vector<Ray> rays = SphereLines(1 << 20, 42);
  return rays;
}

void BM_HitDistance_Wuson(benchmark::State& state) {
  const Tracer& t = GetTracer(kWuson);
  const auto& rays = Lines();
  size_t i = static_cast<size_t>(state.thread_index()) * 7919 % rays.size();
  int64_t hits = 0, n = 0;
  for (auto _ : state) {
    for (int k = 0; k < 256; ++k) {
      double d = t.HitDistance(rays[i]);
      hits += std::isfinite(d);
      i = (i + 1) & (rays.size() - 1);
    }
    n += 256;
  }
  state.SetItemsProcessed(n);
  state.counters["hit_fraction"] = benchmark::Counter(static_cast<double>(hits) / std::max<int64_t>(n, 1),
                                                      benchmark::Counter::kAvgThreads);
}
BENCHMARK(BM_HitDistance_Wuson)->Threads(1)->Threads(2)->UseRealTime();

void BM_TraceShaded_Wuson(benchmark::State& state) {
  const Tracer& t = GetTracer(kWuson);
  const auto& rays = Lines();
  size_t i = static_cast<size_t>(state.thread_index()) * 7919 % rays.size();
  Radiance out[256];
  float ht[256];
  std::vector<Ray> batch(256);
  int64_t n = 0;
  for (auto _ : state) {
    for (int k = 0; k < 256; ++k) batch[k] = rays[(i + k) & (rays.size() - 1)];
    i = (i + 256) & (rays.size() - 1);
    t.TraceRays(batch.data(), 256, out, ht);
    benchmark::DoNotOptimize(out[0]);
    n += 256;
  }
  state.SetItemsProcessed(n);
}
BENCHMARK(BM_TraceShaded_Wuson)->Threads(1)->Threads(2)->UseRealTime();

// One 300x300 ground-truth frame of the built-in multi-object scene, 1 ray per
// pixel (primary + shadow + reflection rays), all cores given by the argument.
void BM_GroundTruth_Spheres300(benchmark::State& state) {
  const Tracer& t = GetTracer("spheres");
  Camera cam = StandardViewpoints(300, 300)[0];
  int threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    Image img = RenderGroundTruth(t, cam, threads, 1);
    benchmark::DoNotOptimize(img.rgb.data());
  }
  state.SetItemsProcessed(state.iterations() * 300 * 300);
}
BENCHMARK(BM_GroundTruth_Spheres300)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace lf
