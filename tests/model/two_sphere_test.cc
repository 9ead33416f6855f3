// 2SP model: sampling, builder, codec (round trip, progressive prefixes,
// partial chunk sets, corruption), renderer against the ground truth, and the
// lfbuild 2sp command line on bad input.
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <tuple>

#include <gtest/gtest.h>

#include "common/acquire/build_2sp.h"
#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/model_file.h"
#include "common/geometry/locator.h"
#include "common/geometry/ray_sphere.h"
#include "common/geometry/sphere.h"
#include "common/model/two_sphere.h"
#include "common/model/two_sphere_rans.h"
#include "common/render/metrics.h"
#include "common/render/render_2sp.h"

namespace lf {
namespace {

using geometry::Corners;
using geometry::Generator;
using geometry::PatchId;
using model::TwoSphereModel;

std::unique_ptr<Tracer> MakeTracer(const std::string& name) {
  auto s = LoadScene(name);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  auto t = Tracer::Create(std::move(s).value());
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  return std::move(t).value();
}

TwoSphereModel Build(const Tracer& tr, int level, double threshold, uint32_t K, int threads,
                     TwoSphereBuildStats* st = nullptr, uint64_t seed = 7) {
  TwoSphereBuildOptions o;
  o.max_level = level;
  o.threshold = threshold;
  o.rays_per_pair = K;
  o.threads = threads;
  o.seed = seed;
  o.quiet = true;
  auto m = BuildTwoSphere(tr, o, st);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return std::move(m).value();
}

// Model file bytes (header with params and codebook) of an encoded model.
// Coding 1 gives a file as encoders before coding 2 wrote it (params.format_version 1),
// coding 2 one as encoders before coding 3 wrote it.
std::vector<uint8_t> FileBytes(TwoSphereModel m, uint32_t codebook, int threads = 0,
                               uint32_t coding = model::kTwoSphereFormatStreams, uint32_t chunk_raw_bytes = 0) {
  model::TwoSphereEncodeOptions eo;
  if (chunk_raw_bytes) eo.target_chunk_raw_bytes = chunk_raw_bytes;
  eo.codebook_size = codebook;
  eo.threads = threads;
  eo.zstd_level = 3;
  eo.chunk_coding = coding;
  m.params.set_format_version(coding == model::kTwoSphereCodingSmaller ? model::kTwoSphereFormatVersion : coding);
  auto enc = model::EncodeTwoSphere(m, eo);
  EXPECT_TRUE(enc.ok()) << enc.status().ToString();
  codec::ModelWriter w(codec::ModelKind::kTwoSphere);
  for (const auto& c : enc->chunks) EXPECT_TRUE(w.AddChunk(c.level, c.key(), c.payload, 3).ok());
  codec::ModelHeader h;
  h.set_kind(lf::model::MODEL_KIND_TWO_SPHERE);
  h.set_max_level(m.params.max_level());
  if (enc->has_codebook) {
    m.params.set_block_codebook(0);
    *h.add_codebooks() = enc->codebook;
  } else {
    m.params.set_block_codebook(-1);
  }
  h.set_params(m.params.SerializeAsString());
  std::string hb = h.SerializeAsString();
  auto bytes = w.FinishToBytes(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(hb.data()), hb.size()));
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return std::move(bytes).value();
}

codec::ModelReader Reader(std::vector<uint8_t> bytes) {
  auto r = codec::ModelReader::FromBytes(std::move(bytes), "t.lfm");
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return std::move(r).value();
}

std::vector<model::RawChunk> RawChunks(const codec::ModelReader& r) {
  std::vector<model::RawChunk> v;
  for (const auto& info : r.chunks()) {
    auto raw = r.ReadChunk(info.index);
    EXPECT_TRUE(raw.ok());
    v.push_back({info, std::move(raw).value()});
  }
  return v;
}

// ---- Sampling ---------------------------------------------------------------

TEST(SphericalTriangleSampling, InsideAndUniformAtLevels0And6) {
  geometry::Locator loc(Generator::k2SP, 7);
  for (int level : {0, 6}) {
    PatchId id = PatchId::FromDense(level, 12345 % geometry::PatchCount(Generator::k2SP, level));
    Corners c = geometry::PatchCorners(Generator::k2SP, id);
    auto kids = geometry::ChildCorners(c);
    double area = geometry::SphericalArea(c);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(0, 1);
    const int n = 40000;
    int counts[4] = {0, 0, 0, 0};
    for (int i = 0; i < n; ++i) {
      glm::dvec3 p = SampleSphericalTriangle(c, u(rng), u(rng));
      ASSERT_NEAR(glm::length(p), 1.0, 1e-12);
      PatchId got = loc.Locate(p, level + 1);
      ASSERT_EQ(got.Parent(), id) << "level " << level << " sample " << i;
      counts[got.ChildSlot()]++;
    }
    // Chi-square against the children's area fractions (3 dof; 16.3 = p 0.001).
    double chi2 = 0;
    for (int s = 0; s < 4; ++s) {
      double expect = n * geometry::SphericalArea(kids[s]) / area;
      chi2 += (counts[s] - expect) * (counts[s] - expect) / expect;
    }
    EXPECT_LT(chi2, 16.3) << "level " << level;
  }
}

TEST(SphericalTriangleSampling, CornersOfTheUnitSquare) {
  Corners c = geometry::TopCorners(Generator::k2SP, 5);
  // u1 = 0 gives corner A's edge to... every output stays on the sphere and
  // within the triangle's cone (up to rounding).
  for (double u1 : {0.0, 1e-300, 0.5, 1.0 - 1e-16, 1.0})
    for (double u2 : {0.0, 0.5, 1.0}) {
      glm::dvec3 p = SampleSphericalTriangle(c, u1, u2);
      EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
      EXPECT_NEAR(glm::length(p), 1.0, 1e-12);
      for (int k = 0; k < 3; ++k)
        EXPECT_GE(glm::dot(p, glm::cross(c[(k + 1) % 3], c[(k + 2) % 3])), -1e-12) << u1 << " " << u2;
    }
}

TEST(TwoSphereLevel, DisplaySizeRule) {
  EXPECT_EQ(LevelForDisplaySize(300), 5);
  EXPECT_EQ(LevelForDisplaySize(600), 6);
  EXPECT_EQ(LevelForDisplaySize(150), 4);
  EXPECT_EQ(LevelForDisplaySize(1), 0);
  EXPECT_EQ(LevelForDisplaySize(1 << 30), model::kMaxTwoSphereLevel);
}

// ---- Builder ----------------------------------------------------------------

TEST(TwoSphereBuild, SameBytesWithOneAndTwoThreads) {
  auto tr = MakeTracer("spheres");
  TwoSphereModel a = Build(*tr, 1, 1e-3, 2, 1);
  TwoSphereModel b = Build(*tr, 1, 1e-3, 2, 2);
  EXPECT_EQ(FileBytes(a, 64, 1), FileBytes(b, 64, 2));
  TwoSphereModel c = Build(*tr, 1, 1e-3, 2, 2, nullptr, /*seed=*/8);
  EXPECT_NE(FileBytes(a, 0), FileBytes(c, 0)) << "a different seed should change the colours";
}

TEST(TwoSphereBuild, ThresholdInfinityAndZero) {
  auto tr = MakeTracer("torus");
  TwoSphereBuildStats inf_st, zero_st, mid_st;
  TwoSphereModel inf = Build(*tr, 2, std::numeric_limits<double>::infinity(), 1, 0, &inf_st);
  EXPECT_EQ(inf_st.nodes_per_level, (std::vector<uint64_t>{3600, 0, 0}));
  EXPECT_EQ(inf_st.rays_uniform_equivalent, 3600ull * 256);
  // Roots are evaluated (their 16 children traced) but never refined.
  EXPECT_LE(inf_st.rays_traced, 3600ull * 16);
  for (uint32_t c : inf.levels[0].child) EXPECT_EQ(c, model::kLeaf);
  TwoSphereModel zero = Build(*tr, 2, 0.0, 1, 0, &zero_st);
  TwoSphereModel mid = Build(*tr, 2, 1e-2, 1, 0, &mid_st);
  EXPECT_GT(zero_st.nodes_per_level[1], mid_st.nodes_per_level[1]);
  EXPECT_GE(mid_st.nodes_per_level[1], 1u);
  // Threshold 0 refines every node whose children differ at all: the only
  // leaves above the last level are uniform ones (background) or culled ones.
  EXPECT_LT(zero_st.rays_traced, zero_st.rays_uniform_equivalent) << "culling saves rays even at threshold 0";
  EXPECT_GT(zero_st.nodes_culled, 0u) << "the torus leaves many pairs that cannot see it";
}

TEST(TwoSphereBuild, RejectsBadOptions) {
  auto tr = MakeTracer("cube");
  TwoSphereBuildOptions o;
  o.quiet = true;
  o.max_level = model::kMaxTwoSphereLevel + 1;
  EXPECT_EQ(BuildTwoSphere(*tr, o, nullptr).status().code(), Status::Code::kInvalidArgument);
  o.max_level = 1;
  o.threshold = -1e-9;
  EXPECT_EQ(BuildTwoSphere(*tr, o, nullptr).status().code(), Status::Code::kInvalidArgument);
  o.threshold = std::nan("");
  EXPECT_EQ(BuildTwoSphere(*tr, o, nullptr).status().code(), Status::Code::kInvalidArgument);
  o.threshold = 1e-3;
  o.rays_per_pair = 0;
  EXPECT_EQ(BuildTwoSphere(*tr, o, nullptr).status().code(), Status::Code::kInvalidArgument);
}

TEST(TwoSphereBuild, CulledPairsSeeOnlyBackground) {
  auto tr = MakeTracer("torus");
  auto bounds = SceneBoundSpheres(tr->scene());
  ASSERT_FALSE(bounds.empty());
  std::mt19937_64 rng(5);
  int culled = 0;
  for (int trial = 0; trial < 4000 && culled < 200; ++trial) {
    PatchId a = PatchId::FromDense(3, rng() % geometry::PatchCount(Generator::k2SP, 3));
    PatchId b = PatchId::FromDense(3, rng() % geometry::PatchCount(Generator::k2SP, 3));
    Corners ca = geometry::PatchCorners(Generator::k2SP, a), cb = geometry::PatchCorners(Generator::k2SP, b);
    if (!PairMissesBounds(ca, cb, bounds)) continue;
    ++culled;
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < 20; ++k) {
      glm::dvec3 p = SampleSphericalTriangle(ca, u(rng), u(rng)), q = SampleSphericalTriangle(cb, u(rng), u(rng));
      EXPECT_TRUE(std::isinf(tr->HitDistance(Ray{p, q - p})));
    }
  }
  EXPECT_GT(culled, 50);
  // The unit sphere itself (a bound that touches every chord) culls nothing.
  Corners c0 = geometry::TopCorners(Generator::k2SP, 0);
  EXPECT_FALSE(PairMissesBounds(c0, c0, {BoundSphere{glm::dvec3(0), 1.0}}));
}

// ---- Codec ------------------------------------------------------------------

class TwoSphereCodec : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tracer_ = MakeTracer("cube").release();
    built_ = new TwoSphereModel(Build(*tracer_, 2, 5e-4, 2, 0, &stats_));
    vq_file_ = new std::vector<uint8_t>(FileBytes(*built_, 256));
    plain_file_ = new std::vector<uint8_t>(FileBytes(*built_, 0));
    vq_v1_file_ = new std::vector<uint8_t>(FileBytes(*built_, 256, 0, model::kTwoSphereFormatPlain));
    plain_v1_file_ = new std::vector<uint8_t>(FileBytes(*built_, 0, 0, model::kTwoSphereFormatPlain));
  }
  static void TearDownTestSuite() {
    delete tracer_;
    delete built_;
    delete vq_file_;
    delete plain_file_;
    delete vq_v1_file_;
    delete plain_v1_file_;
  }
  static Tracer* tracer_;
  static TwoSphereModel* built_;
  static TwoSphereBuildStats stats_;
  static std::vector<uint8_t>* vq_file_;
  static std::vector<uint8_t>* plain_file_;
  // The same models in chunk coding 1 (files written before coding 2 existed).
  static std::vector<uint8_t>* vq_v1_file_;
  static std::vector<uint8_t>* plain_v1_file_;
};
Tracer* TwoSphereCodec::tracer_ = nullptr;
TwoSphereModel* TwoSphereCodec::built_ = nullptr;
TwoSphereBuildStats TwoSphereCodec::stats_;
std::vector<uint8_t>* TwoSphereCodec::vq_file_ = nullptr;
std::vector<uint8_t>* TwoSphereCodec::plain_file_ = nullptr;
std::vector<uint8_t>* TwoSphereCodec::vq_v1_file_ = nullptr;
std::vector<uint8_t>* TwoSphereCodec::plain_v1_file_ = nullptr;

TEST_F(TwoSphereCodec, LosslessWithoutVq) {
  auto m = model::DecodeTwoSphere(Reader(*plain_file_));
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ASSERT_EQ(m->levels_held(), 3);
  ASSERT_GT(built_->levels[2].size(), 0u);
  for (int l = 0; l < 3; ++l) {
    EXPECT_EQ(m->levels[l].rgb, built_->levels[l].rgb) << l;
    EXPECT_EQ(m->levels[l].child, built_->levels[l].child) << l;
    EXPECT_EQ(m->levels[l].pair_start, built_->levels[l].pair_start) << l;
  }
}

TEST_F(TwoSphereCodec, VqKeepsStructureAndRefinedColours) {
  auto m = model::DecodeTwoSphere(Reader(*vq_file_));
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ASSERT_EQ(m->levels_held(), 3);
  double sse = 0;
  uint64_t n = 0;
  for (int l = 0; l < 3; ++l) {
    EXPECT_EQ(m->levels[l].child, built_->levels[l].child) << l;
    for (size_t i = 0; i < m->levels[l].size(); ++i) {
      if (m->levels[l].child[i] != model::kLeaf) { EXPECT_EQ(m->levels[l].rgb[i], built_->levels[l].rgb[i]); }
      for (int c = 0; c < 3; ++c) {
        double d = double(model::RgbChannel(m->levels[l].rgb[i], c)) - model::RgbChannel(built_->levels[l].rgb[i], c);
        sse += d * d;
        ++n;
      }
    }
  }
  EXPECT_LT(std::sqrt(sse / n), 12.0) << "VQ error per channel, 8-bit units";
  EXPECT_LT(vq_file_->size(), plain_file_->size() + 256 * 48 + 200);
}

TEST_F(TwoSphereCodec, ProgressivePrefixEqualsLevelCap) {
  auto full = model::DecodeTwoSphere(Reader(*vq_file_));
  ASSERT_TRUE(full.ok());
  TwoSphereRenderer rf(*full);
  Camera cam;
  cam.eye = {1.8, 1.1, 2.0};
  cam.width = cam.height = 64;
  for (int k = 1; k <= 3; ++k) {
    auto prefix = model::DecodeTwoSphere(Reader(*vq_file_), k);
    ASSERT_TRUE(prefix.ok());
    EXPECT_EQ(prefix->levels_held(), k);
    TwoSphereRenderer rp(*prefix);
    for (auto kernel : {TwoSphereKernel::kConstant, TwoSphereKernel::kLinear}) {
      TwoSphereRenderOptions o;
      o.kernel = kernel;
      o.prefilter = false;
      o.levels = k;
      Image a = rf.Render(cam, o);
      o.levels = -1;
      Image b = rp.Render(cam, o);
      EXPECT_EQ(a.rgb, b.rgb) << "k=" << k << " " << TwoSphereKernelName(kernel);
    }
  }
}

// A streaming client's partial model: the deepest level held for only some
// top-level pairs. A pixel whose pair lacks that level is drawn exactly as by
// the levels complete (both kernels: the linear kernel interpolates between
// the centres of the level the pair holds, not that level's nodes laid on the
// finer level's patches); the pixels of pairs that hold it are drawn from it.
TEST_F(TwoSphereCodec, PartialLevelDrawsTheLevelsHeldWherePairsLackIt) {
  codec::ModelReader r = Reader(FileBytes(*built_, 256, 0, model::kTwoSphereFormatStreams, 4096));
  auto chunks = RawChunks(r);
  std::vector<model::RawChunk> some;
  int l2 = 0, l2_kept = 0;
  for (const auto& c : chunks) {
    if (c.info.level < 2) some.push_back(c);
    else if (l2++ % 2 == 0) { some.push_back(c); ++l2_kept; }
  }
  ASSERT_GE(l2, 3);
  auto partial = model::DecodeTwoSphereChunks(r.header_message(), some);
  auto prefix = model::DecodeTwoSphereChunks(r.header_message(),
      std::vector<model::RawChunk>(some.begin(), some.end() - l2_kept));
  auto full = model::DecodeTwoSphereChunks(r.header_message(), chunks);
  ASSERT_TRUE(partial.ok() && prefix.ok() && full.ok());
  ASSERT_EQ(partial->levels_held(), 3);
  ASSERT_EQ(prefix->levels_held(), 2);
  TwoSphereRenderer rp(*partial), ra(*prefix), rf(*full);
  const geometry::Locator loc(Generator::k2SP, 0);
  int64_t lacking = 0, holding = 0, holding_deeper = 0;
  for (const glm::dvec3& eye : {glm::dvec3(1.8, 1.1, 2.0), glm::dvec3(-2.2, 0.4, 1.0), glm::dvec3(0.3, -1.9, -1.6)}) {
    Camera cam;
    cam.eye = eye;
    cam.width = cam.height = 64;
    for (auto kernel : {TwoSphereKernel::kConstant, TwoSphereKernel::kLinear}) {
      TwoSphereRenderOptions o;
      o.kernel = kernel;
      o.prefilter = false;
      Image p = rp.Render(cam, o), a = ra.Render(cam, o), f = rf.Render(cam, o);
      geometry::SphereRaster(cam).Run([&](int x, int y, const geometry::SphereHit& hit) {
        const int pair = loc.Locate(hit.entry, 0).face() * model::kTopFaces2sp + loc.Locate(hit.exit, 0).face();
        const float* pp = p.at(x, y);
        const float* pa = a.at(x, y);
        const float* pf = f.at(x, y);
        if (partial->levels[2].pair_held[pair] == 0) {
          ++lacking;
          EXPECT_TRUE(pp[0] == pa[0] && pp[1] == pa[1] && pp[2] == pa[2])
              << TwoSphereKernelName(kernel) << " pixel " << x << "," << y;
        } else {
          ++holding;
          if (kernel == TwoSphereKernel::kConstant) {
            EXPECT_TRUE(pp[0] == pf[0] && pp[1] == pf[1] && pp[2] == pf[2]) << "pixel " << x << "," << y;
          }
          holding_deeper += pp[0] != pa[0] || pp[1] != pa[1] || pp[2] != pa[2];
        }
      }, 0, cam.height);
    }
  }
  EXPECT_GT(lacking, 500);
  EXPECT_GT(holding, 500);
  EXPECT_GT(holding_deeper, 100) << "the pairs that hold level 2 are drawn from it";
}

TEST_F(TwoSphereCodec, PartialChunkSets) {
  codec::ModelReader r = Reader(*vq_file_);
  auto chunks = RawChunks(r);
  ASSERT_GE(chunks.size(), 3u);
  // Without level 1, the level-2 chunks are pending and only the roots decode.
  std::vector<model::RawChunk> no_l1;
  for (const auto& c : chunks)
    if (c.info.level != 1) no_l1.push_back(c);
  int pending = 0;
  auto m = model::DecodeTwoSphereChunks(r.header_message(), no_l1, &pending);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->levels_held(), 1);
  EXPECT_GE(pending, 1);
  for (size_t i = 0; i < m->levels[0].size(); ++i)
    EXPECT_EQ(m->levels[0].child[i] == model::kLeaf, built_->levels[0].child[i] == model::kLeaf);
  // Any order gives the same model as the file order.
  std::vector<model::RawChunk> rev(chunks.rbegin(), chunks.rend());
  auto a = model::DecodeTwoSphereChunks(r.header_message(), rev, &pending);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(pending, 0);
  EXPECT_EQ(a->levels[2].rgb, model::DecodeTwoSphere(r)->levels[2].rgb);
  // No chunks at all: an empty model that renders the background.
  auto e = model::DecodeTwoSphereChunks(r.header_message(), {}, &pending);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->levels_held(), 0);
}

// Re-encodes the VQ model's chunks with one payload modified by `edit`.
Status DecodeWithEdit(const std::vector<uint8_t>& file, uint32_t level,
                      const std::function<void(std::vector<uint8_t>*)>& edit) {
  codec::ModelReader r = Reader(file);
  auto chunks = RawChunks(r);
  for (auto& c : chunks)
    if (c.info.level == level) {
      edit(&c.payload);
      break;
    }
  return model::DecodeTwoSphereChunks(r.header_message(), chunks).status();
}

void ExpectCorruption(const Status& s, const std::string& needle) {
  EXPECT_EQ(s.code(), Status::Code::kCorruption) << s.ToString();
  EXPECT_NE(s.message().find(needle), std::string::npos) << s.ToString();
  EXPECT_NE(s.message().find("chunk "), std::string::npos) << s.ToString();
}

void ExpectSameNodes(const TwoSphereModel& a, const TwoSphereModel& b, const std::string& what) {
  ASSERT_EQ(a.levels_held(), b.levels_held()) << what;
  EXPECT_EQ(a.background_rgb, b.background_rgb) << what;
  for (int l = 0; l < a.levels_held(); ++l) {
    EXPECT_EQ(a.levels[l].rgb, b.levels[l].rgb) << what << " level " << l;
    EXPECT_EQ(a.levels[l].child, b.levels[l].child) << what << " level " << l;
    EXPECT_EQ(a.levels[l].pair_start, b.levels[l].pair_start) << what << " level " << l;
    EXPECT_EQ(a.levels[l].pair_held, b.levels[l].pair_held) << what << " level " << l;
  }
}

// A streaming viewer's incremental decode: the complete levels of what it
// decoded before, extended by the chunks that came since, equal a rebuild
// from all chunks, for every arrival point and every earlier decode point
// (several chunks per level, so partial levels on both sides).
TEST_F(TwoSphereCodec, ExtendingTheCompleteLevelsEqualsTheFullDecode) {
  codec::ModelReader r = Reader(FileBytes(*built_, 256, 0, model::kTwoSphereFormatStreams, 4096));
  auto chunks = RawChunks(r);
  int per_level[3] = {0, 0, 0};
  for (const auto& c : chunks) ++per_level[c.info.level];
  ASSERT_GE(per_level[1], 2);
  ASSERT_GE(per_level[2], 3);
  const auto header = r.header_message();
  auto prefix = [&](size_t n) { return std::vector<model::RawChunk>(chunks.begin(), chunks.begin() + n); };
  for (size_t n = 0; n <= chunks.size(); ++n) {
    auto full = model::DecodeTwoSphereChunks(header, prefix(n));
    ASSERT_TRUE(full.ok()) << full.status().ToString();
    // Earlier decodes: none, level 0 only or partial, and points within and
    // just before n (the base's last level linked to a partial one).
    std::set<size_t> earlier = {0, 1, n / 3, n / 2, n > 0 ? n - 1 : 0, n};
    for (size_t m : earlier) {
      if (m > n) continue;
      auto before = model::DecodeTwoSphereChunks(header, prefix(m));
      ASSERT_TRUE(before.ok());
      TwoSphereModel base = model::CompleteLevels(*before);
      EXPECT_EQ(base.levels_held(), model::CompleteLevelCount(*before));
      std::vector<model::RawChunk> rest;
      for (size_t i = 0; i < n; ++i)
        if (static_cast<int>(chunks[i].info.level) >= base.levels_held()) rest.push_back(chunks[i]);
      auto ext = model::ExtendTwoSphereChunks(header, std::move(base), rest);
      ASSERT_TRUE(ext.ok()) << ext.status().ToString();
      ExpectSameNodes(*ext, *full, "n=" + std::to_string(n) + " m=" + std::to_string(m));
      // The same from the complete levels and the partial one after them:
      // only the chunks it lacks are decoded.
      TwoSphereModel base2 = model::ExtendableLevels(*before);
      EXPECT_EQ(base2.levels_held(), std::min(model::CompleteLevelCount(*before) + 1, before->levels_held()));
      std::vector<bool> in_base(chunks.size(), false);
      for (size_t i = 0; i < m; ++i) {
        const int lv = static_cast<int>(chunks[i].info.level);
        const uint32_t q = static_cast<uint32_t>(chunks[i].info.key >> 32);
        in_base[i] = lv < base2.levels_held() && base2.levels[lv].pair_held[q] != 0;
      }
      std::vector<model::RawChunk> rest2;
      for (size_t i = 0; i < n; ++i)
        if (!in_base[i]) rest2.push_back(chunks[i]);
      auto ext2 = model::ExtendTwoSphereChunks(header, std::move(base2), rest2);
      ASSERT_TRUE(ext2.ok()) << ext2.status().ToString();
      ExpectSameNodes(*ext2, *full, "partial base n=" + std::to_string(n) + " m=" + std::to_string(m));
    }
  }
  // The complete model extends to itself.
  auto all = model::DecodeTwoSphereChunks(header, chunks);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(model::CompleteLevelCount(*all), 3);
  auto same = model::ExtendTwoSphereChunks(header, model::CompleteLevels(*all), {});
  ASSERT_TRUE(same.ok());
  ExpectSameNodes(*same, *all, "complete");
}

TEST_F(TwoSphereCodec, ExtendRefusesAnIncompleteBaseAndChunksItHolds) {
  codec::ModelReader r = Reader(FileBytes(*built_, 256, 0, model::kTwoSphereFormatStreams, 4096));
  auto chunks = RawChunks(r);
  const auto header = r.header_message();
  // Level 0 and the first level-1 chunk: level 1 is partial.
  std::vector<model::RawChunk> some;
  for (const auto& c : chunks)
    if (c.info.level == 0) some.push_back(c);
  for (const auto& c : chunks)
    if (c.info.level == 1) {
      some.push_back(c);
      break;
    }
  auto partial = model::DecodeTwoSphereChunks(header, some);
  ASSERT_TRUE(partial.ok());
  ASSERT_EQ(partial->levels_held(), 2);
  EXPECT_EQ(model::CompleteLevelCount(*partial), 1);
  // A partial last level extends; a chunk at pairs it holds is refused.
  auto last_partial = model::ExtendTwoSphereChunks(header, *partial, {});
  ASSERT_TRUE(last_partial.ok()) << last_partial.status().ToString();
  ExpectCorruption(model::ExtendTwoSphereChunks(header, *partial, {some.back()}).status(), "already holds");
  // A truncated, an oversized and a corrupted chunk of the partial level are
  // named as in the full decode.
  std::vector<model::RawChunk> l1_rest;
  for (const auto& c : chunks)
    if (c.info.level == 1 && partial->levels[1].pair_held[c.info.key >> 32] == 0) l1_rest.push_back(c);
  ASSERT_FALSE(l1_rest.empty());
  auto edited = [&](auto edit) {
    std::vector<model::RawChunk> v = l1_rest;
    edit(&v[0].payload);
    return model::ExtendTwoSphereChunks(header, *partial, v).status();
  };
  ExpectCorruption(edited([](auto* p) { p->resize(10); }), "shorter than the 28-byte header");
  ExpectCorruption(edited([](auto* p) { p->push_back(0); }), "");
  ExpectCorruption(edited([](auto* p) { (*p)[0] ^= 1; }), "bad payload magic");
  {
    auto ok = model::ExtendTwoSphereChunks(header, *partial, l1_rest);
    ASSERT_TRUE(ok.ok()) << ok.status().ToString();
    EXPECT_EQ(model::CompleteLevelCount(*ok), 2);
  }
  // A partial level before the last is refused.
  auto two_partial = model::DecodeTwoSphereChunks(header, chunks);
  ASSERT_TRUE(two_partial.ok());
  ASSERT_EQ(two_partial->levels_held(), 3);
  two_partial->levels[1].pair_held[7] = 0;
  auto bad = model::ExtendTwoSphereChunks(header, *two_partial, {});
  EXPECT_EQ(bad.status().code(), Status::Code::kInvalidArgument) << bad.status().ToString();
  EXPECT_NE(bad.status().message().find("level 1 of the base model is not complete and not its last"),
            std::string::npos);
  // A chunk of a level the base holds completely.
  auto again = model::ExtendTwoSphereChunks(header, model::CompleteLevels(*partial), {chunks[0]});
  ExpectCorruption(again.status(), "already complete");
  // A base of another model's params.
  TwoSphereModel other = model::CompleteLevels(*partial);
  other.params.set_max_level(other.params.max_level() + 1);
  auto mismatch = model::ExtendTwoSphereChunks(header, std::move(other), {});
  EXPECT_EQ(mismatch.status().code(), Status::Code::kInvalidArgument);
  // A corrupt chunk among the new ones is named as in the full decode.
  std::vector<model::RawChunk> rest;
  for (const auto& c : chunks)
    if (c.info.level >= 1) rest.push_back(c);
  rest[0].payload.resize(10);
  ExpectCorruption(model::ExtendTwoSphereChunks(header, model::CompleteLevels(*partial), rest).status(),
                   "shorter than the 28-byte header");
}

TEST_F(TwoSphereCodec, CorruptPayloadsAreRefusedNamingTheChunk) {
  const auto& f = *vq_v1_file_;  // the plain coding's layout
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { p->resize(10); }), "shorter than the 28-byte header");
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { (*p)[0] ^= 1; }), "bad payload magic");
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { (*p)[4] = 9; }), "unsupported payload version 9");
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { (*p)[5] = 2; }), "differs from the table's");
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { (*p)[6] = 1; }), "reserved bytes");
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { (*p)[8] ^= 1; }), "differs from the table key");
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { (*p)[20] ^= 1; }), "group count");
  ExpectCorruption(DecodeWithEdit(f, 1, [](auto* p) { (*p)[16] ^= 1; }), "not 16 x the group count");
  ExpectCorruption(DecodeWithEdit(f, 2, [](auto* p) { p->pop_back(); }), "body bytes, expected");
  ExpectCorruption(DecodeWithEdit(f, 2, [](auto* p) { p->push_back(0); }), "body bytes, expected");
  ExpectCorruption(DecodeWithEdit(f, 0, [](auto* p) { (*p)[28] = 7; }), "root flag 7");
  // A codeword outside the 256-entry codebook (first VQ group of level 2).
  ExpectCorruption(DecodeWithEdit(f, 2,
                                  [](std::vector<uint8_t>* p) {
                                    uint32_t G = (*p)[20] | ((*p)[21] << 8) | ((*p)[22] << 16) | ((*p)[23] << 24);
                                    size_t cw = 28 + (G + 7) / 8;
                                    (*p)[cw + 1] = 0xFF;
                                  }),
                   "outside the codebook");
}

TEST_F(TwoSphereCodec, RefinedNodeAtTheDeepestLevelIsRefused) {
  codec::ModelReader r = Reader(*plain_v1_file_);
  auto chunks = RawChunks(r);
  for (auto& c : chunks) {
    if (c.info.level != 2) continue;
    auto& p = c.payload;
    uint32_t G = p[20] | (p[21] << 8) | (p[22] << 16) | (p[23] << 24);
    ASSERT_GT(G, 0u);
    p[28 + (G + 7) / 8] = 1;  // first explicit group's mask (no VQ: V = 0)
    break;
  }
  ExpectCorruption(model::DecodeTwoSphereChunks(r.header_message(), chunks).status(), "deepest level");
}

TEST_F(TwoSphereCodec, OverlappingAndOutOfRangeChunks) {
  codec::ModelReader r = Reader(*vq_file_);
  auto chunks = RawChunks(r);
  auto dup = chunks;
  dup.push_back(chunks[0]);
  ExpectCorruption(model::DecodeTwoSphereChunks(r.header_message(), dup).status(), "overlaps");
  auto bad = chunks;
  bad[0].info.key = (uint64_t{5} << 32) | 4000;
  ExpectCorruption(model::DecodeTwoSphereChunks(r.header_message(), bad).status(), "outside 0..3599");
  auto deep = chunks;
  deep.back().info.level = 9;
  ExpectCorruption(model::DecodeTwoSphereChunks(r.header_message(), deep).status(), "above the model's max_level");
}

TEST_F(TwoSphereCodec, DamagedFilesAreRefusedNamingTheChunk) {
  const auto& f = *vq_file_;
  codec::ModelReader r = Reader(f);
  // Flip one byte inside every chunk in turn: the CRC catches it.
  for (const auto& info : r.chunks()) {
    std::vector<uint8_t> bad = f;
    bad[info.offset + info.stored_size / 2] ^= 0x40;
    auto rr = codec::ModelReader::FromBytes(bad, "t.lfm");
    ASSERT_TRUE(rr.ok());
    auto m = model::DecodeTwoSphere(*rr);
    ASSERT_FALSE(m.ok());
    EXPECT_EQ(m.status().code(), Status::Code::kCorruption);
    EXPECT_NE(m.status().message().find("chunk " + std::to_string(info.index)), std::string::npos)
        << m.status().ToString();
  }
  // Truncated anywhere: refused at open.
  for (size_t cut : {size_t{10}, size_t{100}, f.size() / 2, f.size() - 1}) {
    std::vector<uint8_t> t(f.begin(), f.begin() + cut);
    EXPECT_FALSE(codec::ModelReader::FromBytes(t, "t.lfm").ok()) << cut;
  }
  // Bad params: version and level.
  auto h = r.header();
  model::TwoSphereParams p;
  ASSERT_TRUE(p.ParseFromString(h.params()));
  p.set_format_version(4);
  EXPECT_EQ(model::ParseTwoSphereParams(p.SerializeAsString()).status().code(), Status::Code::kCorruption);
  p.set_format_version(3);
  EXPECT_TRUE(model::ParseTwoSphereParams(p.SerializeAsString()).ok());
  p.set_format_version(0);
  EXPECT_EQ(model::ParseTwoSphereParams(p.SerializeAsString()).status().code(), Status::Code::kCorruption);
  p.set_format_version(1);
  p.set_max_level(11);
  EXPECT_EQ(model::ParseTwoSphereParams(p.SerializeAsString()).status().code(), Status::Code::kCorruption);
  EXPECT_EQ(model::ParseTwoSphereParams("\xff\xff").status().code(), Status::Code::kCorruption);
}


// ---- Chunk coding 2 (rANS streams) ---------------------------------------------

void ExpectSameModel(const TwoSphereModel& a, const TwoSphereModel& b) {
  ASSERT_EQ(a.levels_held(), b.levels_held());
  for (int l = 0; l < a.levels_held(); ++l) {
    EXPECT_EQ(a.levels[l].rgb, b.levels[l].rgb) << l;
    EXPECT_EQ(a.levels[l].child, b.levels[l].child) << l;
    EXPECT_EQ(a.levels[l].pair_start, b.levels[l].pair_start) << l;
  }
}

TEST_F(TwoSphereCodec, StreamCodingDecodesToTheSameNodesAsThePlainCoding) {
  for (auto [v2, v1] : {std::pair{vq_file_, vq_v1_file_}, std::pair{plain_file_, plain_v1_file_}}) {
    codec::ModelReader r2 = Reader(*v2), r1 = Reader(*v1);
    for (const auto& c : r2.chunks()) EXPECT_EQ(r2.ReadChunk(c.index)->at(4), model::kTwoSphereFormatStreams);
    for (const auto& c : r1.chunks()) EXPECT_EQ(r1.ReadChunk(c.index)->at(4), model::kTwoSphereFormatPlain);
    auto a = model::DecodeTwoSphere(r2);
    auto b = model::DecodeTwoSphere(r1);  // an old-format file still decodes
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    ExpectSameModel(*a, *b);
    EXPECT_EQ(model::ParseTwoSphereParams(r1.header().params())->format_version(), 1u);
  }
  // Without VQ the stream coding is lossless against the build.
  ExpectSameModel(*model::DecodeTwoSphere(Reader(*plain_file_)), *built_);
}

TEST_F(TwoSphereCodec, RecodingAnOldFileGivesTheNewCodingAndBack) {
  codec::ModelReader old = Reader(*vq_v1_file_);
  auto v2 = model::RecodeTwoSphereFile(old, model::kTwoSphereFormatStreams, 3, 1);
  ASSERT_TRUE(v2.ok()) << v2.status().ToString();
  // The same bytes as encoding in coding 2 directly, whatever the thread count.
  EXPECT_EQ(*v2, *vq_file_);
  EXPECT_EQ(*model::RecodeTwoSphereFile(old, model::kTwoSphereFormatStreams, 3, 3), *v2);
  auto back = model::RecodeTwoSphereFile(Reader(*v2), model::kTwoSphereFormatPlain, 3, 2);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, *vq_v1_file_);
  EXPECT_EQ(model::RecodeTwoSphereFile(old, 4, 3).status().code(), Status::Code::kInvalidArgument);
}

TEST_F(TwoSphereCodec, StreamCodingIsTheSameForAnyThreadCount) {
  EXPECT_EQ(FileBytes(*built_, 256, 1), *vq_file_);
  EXPECT_EQ(FileBytes(*built_, 256, 3), *vq_file_);
}

// The default: per chunk the smaller coding. On the cube's flat colours zstd
// of coding 1 wins (long repeats across channels); never larger than coding 1.
TEST_F(TwoSphereCodec, DefaultCodingTakesTheSmallerPerChunk) {
  for (auto [v2, v1, book] : {std::tuple{vq_file_, vq_v1_file_, 256u}, std::tuple{plain_file_, plain_v1_file_, 0u}}) {
    auto best = FileBytes(*built_, book, 0, model::kTwoSphereCodingSmaller);
    EXPECT_LE(best.size(), v1->size());
    EXPECT_LE(best.size(), v2->size());
    ExpectSameModel(*model::DecodeTwoSphere(Reader(best)), *model::DecodeTwoSphere(Reader(*v1)));
    auto re = model::RecodeTwoSphereFile(Reader(*v1), model::kTwoSphereCodingSmaller, 3, 2);
    ASSERT_TRUE(re.ok());
    EXPECT_EQ(*re, best);
  }
}

// ---- Chunk coding 3 (context-coded streams) -------------------------------------

// The cube model with colours that vary like a scan's (the built-in cube is
// flat, where zstd wins): every level >= 1 node's colour moves by a noise whose
// scale drifts from group to group. The same structure, other colours.
TwoSphereModel NoisyCopy(const TwoSphereModel& in) {
  TwoSphereModel m = in;
  std::mt19937_64 rng(11);
  for (int l = 1; l < m.levels_held(); ++l) {
    double scale = 2;
    for (size_t i = 0; i < m.levels[l].rgb.size(); ++i) {
      if (i % 16 == 0) scale = std::exp(std::uniform_real_distribution<double>(-1, 3.5)(rng));
      std::exponential_distribution<double> e(1.0 / scale);
      const int d = static_cast<int>(e(rng)) * (rng() & 1 ? 1 : -1);
      uint8_t c[3];
      for (int ch = 0; ch < 3; ++ch)
        c[ch] = static_cast<uint8_t>(std::clamp(model::RgbChannel(m.levels[l].rgb[i], ch) + d + (ch == 1 ? 0 : d / 4), 0, 255));
      m.levels[l].rgb[i] = model::PackRgb(c[0], c[1], c[2]);
    }
  }
  return m;
}

// Method of each stream of a coding-2/3 level >= 1 payload.
std::vector<uint8_t> StreamMethods(const std::vector<uint8_t>& payload) {
  std::vector<uint8_t> methods;
  for (size_t at = 28; at + 4 < payload.size();) {
    uint32_t len = payload[at] | (payload[at + 1] << 8) | (payload[at + 2] << 16) | (uint32_t{payload[at + 3]} << 24);
    methods.push_back(payload[at + 4]);
    at += 4 + len;
  }
  return methods;
}

TEST_F(TwoSphereCodec, ContextCodingDecodesToTheSameNodesAndIsSmaller) {
  const TwoSphereModel noisy = NoisyCopy(*built_);
  for (uint32_t book : {0u, 256u}) {
    SCOPED_TRACE(book);
    auto v1 = FileBytes(noisy, book, 0, model::kTwoSphereFormatPlain);
    auto v2 = FileBytes(noisy, book, 0, model::kTwoSphereFormatStreams);
    auto v3 = FileBytes(noisy, book, 0, model::kTwoSphereFormatContext);
    codec::ModelReader r3 = Reader(v3);
    EXPECT_EQ(model::ParseTwoSphereParams(r3.header().params())->format_version(), 3u);
    int context_streams = 0;
    for (const auto& c : r3.chunks()) {
      auto raw = r3.ReadChunk(c.index);
      EXPECT_EQ(raw->at(4), model::kTwoSphereFormatContext);
      if (c.level > 0)
        for (uint8_t m : StreamMethods(*raw)) context_streams += m == model::kStreamContext;
    }
    EXPECT_GT(context_streams, 0);
    auto a = model::DecodeTwoSphere(r3);
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ExpectSameModel(*a, *model::DecodeTwoSphere(Reader(v1)));
    ExpectSameModel(*a, *model::DecodeTwoSphere(Reader(v2)));  // coding-2 files still decode
    if (book == 0) ExpectSameModel(*a, noisy);
    EXPECT_LT(v3.size(), v2.size());
    // Re-coding: 2 -> 3 gives the encoder's bytes for any thread count, and 3 -> 2 gives coding 2's back.
    for (int threads : {1, 3}) {
      auto re3 = model::RecodeTwoSphereFile(Reader(v2), model::kTwoSphereFormatContext, 3, threads);
      ASSERT_TRUE(re3.ok()) << re3.status().ToString();
      EXPECT_EQ(*re3, v3);
    }
    EXPECT_EQ(FileBytes(noisy, book, 1, model::kTwoSphereFormatContext), v3);
    EXPECT_EQ(FileBytes(noisy, book, 3, model::kTwoSphereFormatContext), v3);
    auto back = model::RecodeTwoSphereFile(Reader(v3), model::kTwoSphereFormatStreams, 3, 2);
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, v2);
    // The default (per chunk coding 3 or 1) is coding 3 here, and never larger than either.
    auto best = FileBytes(noisy, book, 0, model::kTwoSphereCodingSmaller);
    EXPECT_LE(best.size(), v1.size());
    EXPECT_LE(best.size(), v3.size());
  }
}

// A coding-2 chunk whose stream says method 3: coding 2 has none.
TEST_F(TwoSphereCodec, ContextMethodInACodingTwoChunkIsRefused) {
  const std::vector<uint8_t> v3 = FileBytes(NoisyCopy(*built_), 0, 0, model::kTwoSphereFormatContext);
  codec::ModelReader r = Reader(v3);
  auto chunks = RawChunks(r);
  bool edited = false;
  for (auto& c : chunks) {
    if (c.info.level == 0) continue;
    auto methods = StreamMethods(c.payload);
    if (std::find(methods.begin(), methods.end(), model::kStreamContext) == methods.end()) continue;
    c.payload[4] = model::kTwoSphereFormatStreams;
    edited = true;
    break;
  }
  ASSERT_TRUE(edited);
  ExpectCorruption(model::DecodeTwoSphereChunks(r.header_message(), chunks).status(), "unknown stream method 3");
}

// Truncated, oversized and corrupted coding-2 chunks: Corruption naming the
// chunk, never a crash; a flipped byte anywhere either fails or decodes.
TEST_F(TwoSphereCodec, CorruptStreamChunksAreRefusedNamingTheChunk) {
  static const std::vector<uint8_t> noisy3 = FileBytes(NoisyCopy(*built_), 0, 0, model::kTwoSphereFormatContext);
  const std::vector<const std::vector<uint8_t>*> files = {vq_file_, plain_file_, &noisy3};
  for (const std::vector<uint8_t>* file : files) {
    const auto& f = *file;
    for (uint32_t level : {1u, 2u}) {
      ExpectCorruption(DecodeWithEdit(f, level, [](auto* p) { p->push_back(0); }), "after the last stream");
      ExpectCorruption(DecodeWithEdit(f, level, [](auto* p) { p->resize(30); }), "truncated length");
      // Every truncation point of the body.
      codec::ModelReader r = Reader(f);
      size_t size = 0;
      for (const auto& c : r.chunks())
        if (c.level == level) {
          size = c.raw_size;
          break;
        }
      for (size_t cut = 28; cut < size; cut += std::max<size_t>(1, size / 97)) {
        Status s = DecodeWithEdit(f, level, [cut](auto* p) { p->resize(cut); });
        EXPECT_EQ(s.code(), Status::Code::kCorruption) << cut << " " << s.ToString();
        EXPECT_NE(s.message().find("chunk "), std::string::npos) << s.ToString();
      }
      for (size_t at = 28; at < size; at += std::max<size_t>(1, size / 61)) {
        Status s = DecodeWithEdit(f, level, [at](auto* p) { (*p)[at] ^= 0x5A; });
        if (!s.ok()) {
          EXPECT_EQ(s.code(), Status::Code::kCorruption) << at << " " << s.ToString();
        }
      }
    }
  }
  // The first stream (group kinds) of a level-2 chunk: its length, its method.
  const auto& f = *vq_file_;
  ExpectCorruption(DecodeWithEdit(f, 2, [](auto* p) { (*p)[31] = 0x7F; }), "group kinds stream: length");
  ExpectCorruption(DecodeWithEdit(f, 2, [](auto* p) { (*p)[32] = 9; }), "unknown stream method 9");
}

// ---- Renderer ---------------------------------------------------------------

// Measured (cube, level 2, K = 2, threshold 5e-4, 256-entry codebook, 96x96,
// mean over the 8 standard viewpoints): constant 27.85 dB, linear 28.47 dB;
// the background-only image scores 16.47 dB. The 20 dB bound sits 8 dB under
// the measurement (room for other seeds and codebooks) and 3.5 dB above the
// background, so a render that lost the object (background only: 16.5 dB)
// fails it; the second bound asks for a clear margin over the background.
TEST_F(TwoSphereCodec, RenderIsCloseToTheGroundTruth) {
  auto m = model::DecodeTwoSphere(Reader(*vq_file_));
  ASSERT_TRUE(m.ok());
  TwoSphereRenderer r(*m);
  double sum_c = 0, sum_l = 0, sum_bg = 0;
  auto views = StandardViewpoints(96, 96);
  for (const Camera& cam : views) {
    Image truth = RenderGroundTruth(*tracer_, cam, 0, 2);
    TwoSphereRenderOptions o;
    Image c = r.Render(cam, o);
    o.kernel = TwoSphereKernel::kLinear;
    Image l = r.Render(cam, o);
    Image bg(cam.width, cam.height);
    TwoSphereModel empty;
    empty.background_rgb = m->background_rgb;
    TwoSphereRenderer(empty).Render(cam, o, &bg);
    sum_c += PsnrDb(c, truth);
    sum_l += PsnrDb(l, truth);
    sum_bg += PsnrDb(bg, truth);
  }
  double n = static_cast<double>(views.size());
  std::printf("mean PSNR: constant %.2f dB, linear %.2f dB, background only %.2f dB\n", sum_c / n, sum_l / n,
              sum_bg / n);
  EXPECT_GT(sum_c / n, 20.0);
  EXPECT_GT(sum_l / n, 20.0);
  EXPECT_GT(sum_c / n, sum_bg / n + 5.0);
  // Linear reconstruction must not lose to constant (it did when the linear
  // kernel read stale corners from the locator's hint: streaks along rows).
  EXPECT_GT(sum_l / n, sum_c / n);
}

TEST_F(TwoSphereCodec, ExtremeCameras) {
  auto m = model::DecodeTwoSphere(Reader(*vq_file_));
  ASSERT_TRUE(m.ok());
  TwoSphereRenderer r(*m);
  TwoSphereRenderStats st;
  Camera inside;
  inside.eye = {0.1, 0.2, 0.3};
  inside.target = {0, 0, -1};
  inside.width = inside.height = 16;
  for (auto kernel : {TwoSphereKernel::kConstant, TwoSphereKernel::kLinear}) {
    TwoSphereRenderOptions o;
    o.kernel = kernel;
    Image img = r.Render(inside, o, &st);
    EXPECT_EQ(st.pixels_hit, 16 * 16) << "an eye inside the sphere sees it everywhere";
    for (float v : img.rgb) EXPECT_TRUE(std::isfinite(v));
  }
  Camera far;
  far.eye = {0, 0, 100};
  far.fov_y_deg = 5;
  far.width = far.height = 16;
  Image img = r.Render(far, {}, &st);
  EXPECT_GT(st.pixels_hit, 0);
  EXPECT_EQ(st.deepest_level, 0) << "a distant view pre-filters to the roots";
  Camera tiny = far;
  tiny.eye = {0, 0, 3};
  tiny.fov_y_deg = 170;
  tiny.width = tiny.height = 256;
  r.Render(tiny, {}, &st);
  EXPECT_GT(st.pixels_hit, 0);
}

// ---- lfbuild 2sp on bad input ---------------------------------------------

int RunCmd(const std::string& cmd) {
  int rc = std::system((cmd + " >/dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(Lfbuild2sp, BadInputFailsAndLeavesNoFile) {
  std::string dir = ::testing::TempDir() + "/lfbuild2sp_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  std::string out = dir + "/m.lfm";
  std::string base = std::string(LFBUILD_PATH) + " 2sp --quiet --rays-per-pair 1 --max-level 1 -o " + out;
  EXPECT_NE(RunCmd(base + " --scene /nonexistent/mesh.obj"), 0);
  EXPECT_NE(RunCmd(base + " --scene cube --threshold -1"), 0);
  EXPECT_NE(RunCmd(std::string(LFBUILD_PATH) + " 2sp --scene cube --max-level 11 -o " + out), 0);
  EXPECT_NE(RunCmd(base + " --scene cube --codebook 70000"), 0);
  EXPECT_NE(RunCmd(std::string(LFBUILD_PATH) + " 2sp --scene cube -o /nonexistent-dir/m.lfm"), 0);
  EXPECT_FALSE(std::filesystem::exists(out));
  // And a good one works, with the JSON contract.
  EXPECT_EQ(RunCmd(base + " --scene cube --codebook 16 --json"), 0);
  EXPECT_TRUE(std::filesystem::exists(out));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace lf
