// SPP frames without per-frame setup: the worker pool, a thread start per
// loop and one thread give bit-identical images; so do repeated frames on
// one renderer (reused per-thread buffers), the Image* overload reusing an
// image of another size, and CollectSppTrianglesInto.
#include <gtest/gtest.h>

#include "common/acquire/ground_truth.h"
#include "common/render/render_spp.h"
#include "common/util/parallel.h"
#include "tests/model/spp_test_util.h"

namespace lf {
namespace {

TEST(SppRenderReuse, PoolSpawnSerialAndReusedBuffersAreBitIdentical) {
  static model::SppModel m = testing::MustLoad(testing::MustBuild("torus", testing::Tiny(2, 32)).file);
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

}  // namespace
}  // namespace lf
