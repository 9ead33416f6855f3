// SPP render speed: 512x512 frames of a level-5 model (20,480 pencils) of the
// torus, from standard viewpoint 0, on all cores. The model is built once at
// start-up at a small image resolution (LF_SPP_BENCH_RES, default 24 texels):
// render cost depends on the pencils and pixels, hardly on texel count.
//   build-spp/tests/bench/render_spp_bench --benchmark_format=json
// Second argument of the frame benchmarks: 0 = the worker pool, 1 = a thread
// start per parallel loop (SetParallelUsePool(false)), side by side.
// A real mesh: with LF_SPP_BENCH_MODEL=<model.lfm> (an SPP model with depth)
// and LF_SPP_BENCH_SCENE=<the mesh it was built from>, BM_Mesh* render that
// model's 512x512 frame at standard viewpoint 0 (linear-large, with and
// without depth correction) beside Embree's 1-spp shaded trace of the same
// mesh and view (RenderGroundTruth, supersample 1: `lftool truth
// --supersample 1`), all cores.
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "common/acquire/build_spp.h"
#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/model_file.h"
#include "common/render/render_spp.h"
#include "common/util/checksum.h"
#include "common/util/parallel.h"

namespace {

// The frame's CRC-32C over its float pixels, as a label ("crc=xxxxxxxx"):
// identical images across builds and options have identical labels.
std::string CrcLabel(const lf::Image& img) {
  char crc[32];
  std::snprintf(crc, sizeof crc, "crc=%08x", lf::Crc32c(img.rgb.data(), img.rgb.size() * sizeof(float)));
  return crc;
}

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

// Renders `cam` with `o` on r over the benchmark's iterations (one warm-up
// frame first: the renderer's buffers and the image grow to this view), with
// the worker pool (use_pool) or a thread start per loop; the label is the
// last frame's CRC. Returns the last frame's statistics.
lf::SppRenderStats RunFrames(benchmark::State& state, const lf::SppRenderer& r, const lf::Camera& cam,
                             const lf::SppRenderOptions& o, bool use_pool) {
  lf::SppRenderStats st;
  lf::SetParallelUsePool(use_pool);
  lf::Image img;
  r.Render(cam, o, &img, &st);
  for (auto _ : state) {
    r.Render(cam, o, &img, &st);
    benchmark::DoNotOptimize(img.rgb.data());
  }
  lf::SetParallelUsePool(true);
  state.counters["pool"] = use_pool;
  state.counters["triangles"] = static_cast<double>(st.triangles);
  state.counters["pencils"] = static_cast<double>(st.pencils_drawn);
  state.SetLabel(CrcLabel(img));
  return st;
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
  RunFrames(state, r, cam, o, state.range(1) == 0);
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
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

BENCHMARK(BM_SppConstant)->ArgsProduct({{3, 5}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppConstantMeasureAngles)->Args({5, 0})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppConstantDepthCorrected)->ArgsProduct({{3, 5}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppLinearSmall)->ArgsProduct({{5}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppLinearLarge)->ArgsProduct({{5}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppLinearLargeDepthCorrected)->ArgsProduct({{5}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SppCollectTriangles)->Arg(3)->Arg(5)->Unit(benchmark::kMicrosecond)->UseRealTime();

// ---- a real mesh (LF_SPP_BENCH_MODEL / LF_SPP_BENCH_SCENE) --------------------
struct Mesh {
  std::unique_ptr<lf::model::SppModel> model;
  std::unique_ptr<lf::Tracer> tracer;
};
const Mesh& MeshData() {
  static Mesh m = [] {
    Mesh out;
    auto reader = lf::codec::ModelReader::Open(std::getenv("LF_SPP_BENCH_MODEL"));
    if (!reader.ok()) std::abort();
    auto model = lf::model::SppModel::FromReader(*reader);
    if (!model.ok()) std::abort();
    out.model = std::make_unique<lf::model::SppModel>(std::move(model).value());
    auto scene = lf::LoadScene(std::getenv("LF_SPP_BENCH_SCENE"));
    if (!scene.ok()) std::abort();
    auto tracer = lf::Tracer::Create(std::move(scene).value());
    if (!tracer.ok()) std::abort();
    out.tracer = std::move(tracer).value();
    return out;
  }();
  return m;
}

// Args: pool (0) or a thread start per loop (1); threads (0 = all cores).
void MeshFrame(benchmark::State& state, bool dc) {
  const Mesh& m = MeshData();
  lf::SppRenderer r(*m.model);
  lf::Camera cam = lf::StandardViewpoints(512, 512)[0];
  lf::SppRenderOptions o;
  o.kernel = lf::SppKernel::kLinearLarge;
  o.depth_correct = dc;
  o.threads = static_cast<int>(state.range(1));
  const lf::SppRenderStats st = RunFrames(state, r, cam, o, state.range(0) == 0);
  state.counters["march_steps"] = static_cast<double>(st.march_steps);
  state.counters["level"] = st.level_drawn;
  state.counters["marches"] = static_cast<double>(st.marches);
}
void BM_MeshLinearLarge(benchmark::State& s) { MeshFrame(s, false); }
void BM_MeshLinearLargeDepthCorrected(benchmark::State& s) { MeshFrame(s, true); }
// Arg: threads (0 = all cores).
void BM_MeshEmbreeTrace1spp(benchmark::State& state) {
  const Mesh& m = MeshData();
  lf::Camera cam = lf::StandardViewpoints(512, 512)[0];
  for (auto _ : state) {
    lf::Image img = lf::RenderGroundTruth(*m.tracer, cam, static_cast<int>(state.range(0)), 1);
    benchmark::DoNotOptimize(img.rgb.data());
  }
}

const bool kMeshRegistered = [] {
  if (!std::getenv("LF_SPP_BENCH_MODEL") || !std::getenv("LF_SPP_BENCH_SCENE")) return false;
  // Process CPU time beside wall-clock time: on a shared machine the CPU
  // time of all threads is the steadier measure of the work a frame takes.
  auto add = [](const char* name, void (*fn)(benchmark::State&), std::initializer_list<std::vector<int64_t>> args) {
    benchmark::internal::Benchmark* b = benchmark::RegisterBenchmark(name, fn);
    for (const std::vector<int64_t>& a : args) b->Args(a);
    b->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();
  };
  add("BM_MeshEmbreeTrace1spp", BM_MeshEmbreeTrace1spp, {{0}, {1}});
  add("BM_MeshLinearLarge", BM_MeshLinearLarge, {{0, 0}, {0, 1}});
  add("BM_MeshLinearLargeDepthCorrected", BM_MeshLinearLargeDepthCorrected, {{0, 0}, {1, 0}, {0, 1}});
  return true;
}();

}  // namespace
