// 2SP render speed: 300x300 frames of a model built once (built-in scene
// "spheres", level LF_2SP_BENCH_LEVEL, default 3, K = 1), constant and linear
// kernels, 1 thread and all cores. items_per_second = frames per second.
//
//   build-x/tests/bench/render_2sp_bench --benchmark_format=json
//   LF_2SP_BENCH_MODEL=m.lfm build-x/tests/bench/render_2sp_bench   (any .lfm)
#include <cstdlib>
#include <memory>
#include <string>

#include <benchmark/benchmark.h>

#include "common/acquire/build_2sp.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/model/two_sphere.h"
#include "common/render/render_2sp.h"
#include "common/util/parallel.h"

namespace {

const lf::model::TwoSphereModel& Model() {
  static std::unique_ptr<lf::model::TwoSphereModel> m = [] {
    if (const char* path = std::getenv("LF_2SP_BENCH_MODEL")) {
      auto l = lf::model::LoadTwoSphere(path);
      if (!l.ok()) std::abort();
      return std::make_unique<lf::model::TwoSphereModel>(std::move(l).value());
    }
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

void BM_Render2sp(benchmark::State& state) {
  const auto& m = Model();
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
  state.SetLabel(std::string(lf::TwoSphereKernelName(o.kernel)) + " threads=" + std::to_string(lf::ThreadCount(o.threads)) +
                 (o.prefilter ? " prefilter" : " deepest"));
}
// Args: kernel (0 constant, 1 linear), threads (0 = all cores), prefilter.
BENCHMARK(BM_Render2sp)
    ->Args({0, 1, 1})->Args({0, 0, 1})->Args({1, 1, 1})->Args({1, 0, 1})
    ->Args({0, 0, 0})->Args({1, 0, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
