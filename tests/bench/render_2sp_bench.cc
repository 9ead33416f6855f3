// 2SP render speed: 300x300 frames, constant and linear kernels, 1 thread and
// all cores. items_per_second = frames per second. The label ends with the
// CRC-32C of the frame's float pixels, so two builds (before/after a change)
// can be checked for bit-identical output in the same run.
//
// Models:
//   BM_Render2sp        a model built once (built-in scene "spheres", level
//                       LF_2SP_BENCH_LEVEL, default 3, K = 1), or the file
//                       LF_2SP_BENCH_MODEL if set;
//   BM_Render2spFile/N  one case set per file of LF_2SP_BENCH_FILES (comma-
//                       separated .lfm paths, e.g. a level-5 model: N is the
//                       file's position in the list), loaded once on first use.
//
//   build-x/tests/bench/render_2sp_bench --benchmark_format=json
//   LF_2SP_BENCH_FILES=wuson-l5.lfm build-x/tests/bench/render_2sp_bench --benchmark_filter=File
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "common/acquire/build_2sp.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/model/two_sphere.h"
#include "common/render/render_2sp.h"
#include "common/util/checksum.h"
#include "common/util/parallel.h"

namespace {

std::unique_ptr<lf::model::TwoSphereModel> LoadOrDie(const std::string& path) {
  auto l = lf::model::LoadTwoSphere(path);
  if (!l.ok()) {
    std::fprintf(stderr, "render_2sp_bench: cannot load %s: %s\n", path.c_str(), l.status().ToString().c_str());
    std::abort();
  }
  return std::make_unique<lf::model::TwoSphereModel>(std::move(l).value());
}

const lf::model::TwoSphereModel& BuiltModel() {
  static std::unique_ptr<lf::model::TwoSphereModel> m = [] {
    if (const char* path = std::getenv("LF_2SP_BENCH_MODEL")) return LoadOrDie(path);
    int level = 3;
    if (const char* e = std::getenv("LF_2SP_BENCH_LEVEL")) level = std::atoi(e);
    auto tracer = lf::Tracer::Create(lf::LoadScene("spheres").value()).value();
    lf::TwoSphereBuildOptions o;
    o.max_level = level;
    o.rays_per_pair = 1;
    o.quiet = true;
    return std::make_unique<lf::model::TwoSphereModel>(lf::BuildTwoSphere(*tracer, o, nullptr).value());
  }();
  return *m;
}

const lf::model::TwoSphereModel& FileModel(const std::string& path) {
  static std::map<std::string, std::unique_ptr<lf::model::TwoSphereModel>> cache;
  auto& m = cache[path];
  if (!m) m = LoadOrDie(path);
  return *m;
}

// Args: kernel (0 constant, 1 linear), threads (0 = all cores), prefilter.
void RenderCase(benchmark::State& state, const lf::model::TwoSphereModel& m) {
  lf::TwoSphereRenderer r(m);
  lf::Camera cam;
  cam.eye = {2.0, 1.2, 2.0};
  cam.fov_y_deg = 40;
  cam.width = cam.height = 300;
  lf::TwoSphereRenderOptions o;
  o.kernel = state.range(0) ? lf::TwoSphereKernel::kLinear : lf::TwoSphereKernel::kConstant;
  o.threads = static_cast<int>(state.range(1));
  o.prefilter = state.range(2) != 0;
  lf::Image img;
  lf::TwoSphereRenderStats st;
  for (auto _ : state) {
    r.Render(cam, o, &img, &st);
    benchmark::DoNotOptimize(img.rgb.data());
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["pixels_hit"] = static_cast<double>(st.pixels_hit);
  state.counters["mean_level"] = st.mean_level;
  state.counters["levels_held"] = m.levels_held();
  char crc[16];
  std::snprintf(crc, sizeof crc, "%08x", lf::Crc32c(img.rgb.data(), img.rgb.size() * sizeof(float)));
  state.SetLabel(std::string(lf::TwoSphereKernelName(o.kernel)) + " threads=" + std::to_string(lf::ThreadCount(o.threads)) +
                 (o.prefilter ? " prefilter" : " deepest") + " crc=" + crc);
}

void BM_Render2sp(benchmark::State& state) { RenderCase(state, BuiltModel()); }
BENCHMARK(BM_Render2sp)
    ->Args({0, 1, 1})->Args({0, 0, 1})->Args({1, 1, 1})->Args({1, 0, 1})
    ->Args({0, 0, 0})->Args({1, 0, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime();
// The same frames with a thread start per parallel loop instead of the worker
// pool (SetParallelUsePool(false)): the pool's gain, side by side.
void BM_Render2spThreadStart(benchmark::State& state) {
  lf::SetParallelUsePool(false);
  RenderCase(state, BuiltModel());
  lf::SetParallelUsePool(true);
}
BENCHMARK(BM_Render2spThreadStart)
    ->Args({0, 0, 1})->Args({1, 0, 1})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// One case set per file of LF_2SP_BENCH_FILES (registered before main runs).
const int kFileCases = [] {
  const char* env = std::getenv("LF_2SP_BENCH_FILES");
  if (!env) return 0;
  std::vector<std::string> paths;
  std::string s = env;
  for (size_t b = 0; b <= s.size();) {
    size_t e = s.find(',', b);
    if (e == std::string::npos) e = s.size();
    if (e > b) paths.push_back(s.substr(b, e - b));
    b = e + 1;
  }
  for (size_t i = 0; i < paths.size(); ++i) {
    std::string path = paths[i];
    benchmark::RegisterBenchmark(("BM_Render2spFile/" + std::to_string(i)).c_str(),
                                 [path](benchmark::State& st) { RenderCase(st, FileModel(path)); })
        ->Args({0, 1, 1})->Args({0, 0, 1})->Args({1, 1, 1})->Args({1, 0, 1})
        ->Unit(benchmark::kMillisecond)->UseRealTime();
  }
  return static_cast<int>(paths.size());
}();

}  // namespace
