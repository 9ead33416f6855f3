// SPP frames without per-frame setup: the worker pool, a thread start per
// loop and one thread give bit-identical images; so do repeated frames on
// one renderer (reused per-thread buffers), the Image* overload reusing an
// image of another size, and CollectSppTrianglesInto.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "common/acquire/ground_truth.h"
#include "common/render/metrics.h"
#include "common/render/render_spp.h"
#include "common/util/checksum.h"
#include "common/util/parallel.h"
#include "tests/model/spp_test_util.h"

// Every allocation of the process is counted (the frame test below asserts
// that a warm frame makes none). The replacements are not inlined: inlined
// into a caller, the compiler would see std::free paired with a new
// expression's allocation (-Wmismatched-new-delete); they are a matched pair
// (malloc / free) however they are called.
namespace {
std::atomic<int64_t> g_allocations{0};
}  // namespace
__attribute__((noinline)) void* operator new(size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
__attribute__((noinline)) void* operator new[](size_t n) { return operator new(n); }
__attribute__((noinline)) void operator delete(void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete[](void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete(void* p, size_t) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete[](void* p, size_t) noexcept { std::free(p); }

namespace lf {
namespace {

const model::SppModel& TorusModel() {
  static model::SppModel m = testing::MustLoad(testing::MustBuild("torus", testing::Tiny(2, 32)).file);
  return m;
}

// Frame CRC-32Cs (float pixels): 3 kernels x (proxy, depth-corrected) x
// views 0 and 3 of a level-2 torus, 96x80. The proxy frames are the
// renderer's from before its frame buffers moved into the renderer, the
// worker pool became a class and the rasteriser was split; the
// depth-corrected ones are those of the flatness test (flat
// sloped triangles not split), the depth-corrected linear-large ones those
// of its float lanes (docs/performance.md has both accuracy sweeps).
// Changing any of them changes a frame.
TEST(SppRenderReuse, FramesMatchTheRecordedCrcs) {
  const auto& m = TorusModel();
  SppRenderer r(m);
  const auto views = StandardViewpoints(96, 80);
  std::string got;
  for (SppKernel k : {SppKernel::kConstant, SppKernel::kLinearSmall, SppKernel::kLinearLarge})
    for (bool dc : {false, true})
      for (int v : {0, 3}) {
        SppRenderOptions o;
        o.kernel = k;
        o.depth_correct = dc;
        Image img = r.Render(views[v], o);
        char buf[16];
        std::snprintf(buf, sizeof buf, "%08x ", Crc32c(img.rgb.data(), img.rgb.size() * sizeof(float)));
        got += buf;
      }
  EXPECT_EQ(got, "9d1bec35 9983714c b48cffc3 608826ec ecff7c3a 62265248 6bb37ec7 e7852a55 e36411b2 98217b87 744f451f 7cde5a43 ");
}

// Frames on one renderer reuse its buffers: after the first frame of each
// view, frames allocate nothing (the pool's workers are running by then, and
// the Image* overload reuses the image) and the buffers' capacity stays the
// same.
TEST(SppRenderReuse, WarmFramesAllocateNothing) {
  const auto& m = TorusModel();
  SppRenderer r(m);
  const auto views = StandardViewpoints(96, 80);
  Image img;
  for (SppKernel k : {SppKernel::kConstant, SppKernel::kLinearSmall, SppKernel::kLinearLarge})
    for (bool dc : {false, true}) {
      SppRenderOptions o;
      o.kernel = k;
      o.depth_correct = dc;
      o.threads = 2;
      for (int v : {0, 3, 5}) r.Render(views[v], o, &img);  // warm: the buffers grow to these views
      const size_t capacity = r.BufferCapacityBytes();
      ASSERT_GT(capacity, 0u);
      const int64_t before = g_allocations.load();
      for (int round = 0; round < 3; ++round)
        for (int v : {5, 0, 3}) r.Render(views[v], o, &img);
      EXPECT_EQ(g_allocations.load() - before, 0) << SppKernelName(k) << " dc " << dc;
      EXPECT_EQ(r.BufferCapacityBytes(), capacity) << SppKernelName(k) << " dc " << dc;
    }
}

TEST(SppRenderReuse, PoolSpawnSerialAndReusedBuffersAreBitIdentical) {
  const auto& m = TorusModel();
  ASSERT_TRUE(m.has_depth());
  SppRenderer r(m);
  const auto views = StandardViewpoints(96, 80);
  Image reused(7, 3, 0.5f);  // wrong size and content: Render overwrites both
  for (SppKernel k : {SppKernel::kConstant, SppKernel::kLinearSmall, SppKernel::kLinearLarge}) {
    for (bool dc : {false, true}) {
      for (int v : {0, 3}) {
        SppRenderOptions o;
        o.kernel = k;
        o.depth_correct = dc;
        o.threads = 2;
        SppRenderStats s_pool, s_spawn, s_one;
        Image pool = r.Render(views[v], o, &s_pool);
        SetParallelUsePool(false);
        Image spawn = r.Render(views[v], o, &s_spawn);
        SetParallelUsePool(true);
        o.threads = 1;
        Image one = r.Render(views[v], o, &s_one);
        r.Render(views[v], o, &reused);
        ASSERT_EQ(pool.width, 96);
        EXPECT_EQ(pool.rgb, spawn.rgb) << SppKernelName(k) << " dc " << dc << " view " << v;
        EXPECT_EQ(pool.rgb, one.rgb) << SppKernelName(k) << " dc " << dc << " view " << v;
        EXPECT_EQ(reused.width, 96);
        EXPECT_EQ(reused.height, 80);
        EXPECT_EQ(pool.rgb, reused.rgb) << SppKernelName(k) << " dc " << dc << " view " << v;
        EXPECT_EQ(s_pool.triangles, s_one.triangles);
        EXPECT_EQ(s_pool.march_steps, s_spawn.march_steps);
        EXPECT_EQ(s_pool.pixels, s_one.pixels);
        EXPECT_GT(s_pool.pixels, 96 * 80 / 2);
        if (dc) {
          EXPECT_GT(s_pool.marches, 0);
        }
      }
    }
  }
  std::vector<SppTriangle> tris(5);  // stale content is replaced
  for (int v = 0; v < 2; ++v) {
    CollectSppTrianglesInto(m, views[v], -1, &tris);
    auto fresh = CollectSppTriangles(m, views[v], -1);
    ASSERT_EQ(tris.size(), fresh.size());
    for (size_t i = 0; i < tris.size(); ++i) {
      EXPECT_EQ(tris[i].node, fresh[i].node);
      EXPECT_EQ(tris[i].screen, fresh[i].screen);
    }
  }
}

// Depth correction does not split the cube's flat faces, however they slope:
// with the default tolerance the frame has about the triangles of a frame
// with no depth splits at all (silhouettes, tmax, the cube's edges), far
// fewer than one that splits wherever corner depths differ; and it is as
// close to the ground truth as the finely split frame.
TEST(SppRenderReuse, FlatFacesAreNotSplit) {
  static model::SppModel cube = testing::MustLoad(testing::MustBuild("cube", testing::Tiny(2, 32)).file);
  SppRenderer r(cube);
  const Camera cam = StandardViewpoints(96, 80)[1];
  const Image truth = RenderGroundTruth(testing::SceneTracer("cube"), cam, 1, 2);
  auto frame = [&](double tol, double* psnr) {
    SppRenderOptions o;
    o.kernel = SppKernel::kLinearLarge;
    o.depth_correct = true;
    o.depth_tolerance = tol;
    SppRenderStats st;
    Image img = r.Render(cam, o, &st);
    auto cmp = CompareImages(truth, img);
    EXPECT_TRUE(cmp.ok());
    *psnr = cmp.ok() ? cmp->psnr_db : 0;
    return st.triangles;
  };
  double p_fine = 0, p_default = 0, p_none = 0;
  const int64_t fine = frame(1e-4, &p_fine), def = frame(2.0, &p_default), none = frame(1e9, &p_none);
  std::printf("triangles: fine %lld default %lld none %lld; PSNR %.3f %.3f %.3f dB\n", static_cast<long long>(fine),
              static_cast<long long>(def), static_cast<long long>(none), p_fine, p_default, p_none);
  EXPECT_LT(def - none, (fine - none) / 4);
  EXPECT_GE(p_default, p_fine - 0.05);
}

// Four first frames at once on one renderer (one Render holds the
// renderer's buffers, the others use their own): every frame equals the same
// view rendered alone.
TEST(SppRenderReuse, ConcurrentFirstFramesMatchSerialFrames) {
  const auto& m = TorusModel();
  const auto views = StandardViewpoints(96, 80);
  for (SppKernel k : {SppKernel::kConstant, SppKernel::kLinearLarge}) {
    SppRenderOptions o;
    o.kernel = k;
    o.depth_correct = true;
    o.threads = 1;
    std::vector<Image> serial;
    for (int v = 0; v < 4; ++v) serial.push_back(SppRenderer(m).Render(views[v], o));
    SppRenderer shared(m);
    std::vector<Image> got(4);
    std::vector<std::thread> threads;
    for (int v = 0; v < 4; ++v) threads.emplace_back([&, v] { got[v] = shared.Render(views[v], o); });
    for (auto& t : threads) t.join();
    for (int v = 0; v < 4; ++v) EXPECT_EQ(got[v].rgb, serial[v].rgb) << SppKernelName(k) << " view " << v;
  }
}

}  // namespace
}  // namespace lf
