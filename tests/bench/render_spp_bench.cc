// SPP render speed: 512x512 frames of a level-5 model (20,480 pencils) of the
// torus, from standard viewpoint 0, on all cores. The model is built once at
// start-up at a small image resolution (LF_SPP_BENCH_RES, default 24 texels):
// render cost depends on the pencils and pixels, hardly on texel count.
//   build-spp/tests/bench/render_spp_bench --benchmark_format=json
#include <cstdlib>
#include <memory>

#include <benchmark/benchmark.h>

#include "common/acquire/build_spp.h"
#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/model_file.h"
#include "common/render/render_spp.h"

namespace {

const lf::model::SppModel& Model() {
  static std::unique_ptr<lf::model::SppModel> m = [] {
    auto scene = lf::LoadScene("torus");
    auto tracer = lf::Tracer::Create(std::move(scene).value());
    lf::SppBuildOptions o;
    o.level = 5;
    const char* res = std::getenv("LF_SPP_BENCH_RES");
    o.resolution = res ? std::atoi(res) : 24;
    o.zstd_level = 1;
    auto built = lf::BuildSpp(**tracer, o);
    if (!built.ok()) std::abort();
    auto reader = lf::codec::ModelReader::FromBytes(std::move(built->file), "bench.lfm");
    auto model = lf::model::SppModel::FromReader(*reader);
    if (!model.ok()) std::abort();
    return std::make_unique<lf::model::SppModel>(std::move(model).value());
  }();
  return *m;
}

void Render(benchmark::State& state, lf::SppKernel kernel, bool dc, bool measure_angles = false) {
  const auto& m = Model();
  lf::SppRenderer r(m);
  lf::Camera cam = lf::StandardViewpoints(512, 512)[0];
  lf::SppRenderOptions o;
  o.kernel = kernel;
  o.depth_correct = dc;
  o.measure_angles = measure_angles;
  o.level = static_cast<int>(state.range(0));
  lf::SppRenderStats st;
  for (auto _ : state) {
    lf::Image img = r.Render(cam, o, &st);
    benchmark::DoNotOptimize(img.rgb.data());
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = static_cast<double>(st.triangles);
  state.counters["pencils"] = static_cast<double>(st.pencils_drawn);
}

void BM_SppConstant(benchmark::State& s) { Render(s, lf::SppKernel::kConstant, false); }
// The same frame with the per-pixel angle statistic on (what lftool render reports).
void BM_SppConstantMeasureAngles(benchmark::State& s) { Render(s, lf::SppKernel::kConstant, false, true); }
void BM_SppConstantDepthCorrected(benchmark::State& s) { Render(s, lf::SppKernel::kConstant, true); }
void BM_SppLinearSmall(benchmark::State& s) { Render(s, lf::SppKernel::kLinearSmall, false); }
void BM_SppLinearLarge(benchmark::State& s) { Render(s, lf::SppKernel::kLinearLarge, false); }
void BM_SppLinearLargeDepthCorrected(benchmark::State& s) { Render(s, lf::SppKernel::kLinearLarge, true); }

void BM_SppCollectTriangles(benchmark::State& state) {
  const auto& m = Model();
  lf::Camera cam = lf::StandardViewpoints(512, 512)[0];
  for (auto _ : state) {
    auto t = lf::CollectSppTriangles(m, cam, static_cast<int>(state.range(0)));
    benchmark::DoNotOptimize(t.data());
  }
}

BENCHMARK(BM_SppConstant)->Arg(3)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppConstantMeasureAngles)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppConstantDepthCorrected)->Arg(3)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppLinearSmall)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppLinearLarge)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppLinearLargeDepthCorrected)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppCollectTriangles)->Arg(3)->Arg(5)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
