// SPP model: angular bounds, builder (determinism, adaptive budget and
// tolerance, bad options), chunk codec and decoder (round trip, progressive
// prefixes, truncated / corrupted / out-of-order input with exact errors),
// and the lfbuild / lftool command lines.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/codec/image_codec.h"
#include "common/util/file.h"
#include "tests/model/spp_test_util.h"
#include "tests/util/shell.h"

namespace lf {
namespace {

using geometry::PatchId;
using model::SppModel;
using model::SppPlane;
using testing::MustBuild;
using testing::MustLoad;
using testing::Tiny;
using testing::kStencilAt;
using testing::StencilBlob;
using testing::WithStencil;

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

TEST(SppGeometry, AngularBoundPerLevelMatchesThePaper) {
  const double expected[] = {37.38, 20.91, 10.81, 5.45, 2.73, 1.37, 0.68};
  for (int l = 0; l <= 6; ++l) EXPECT_NEAR(model::SppAngularBoundDeg(l), expected[l], 0.006) << "level " << l;
}

TEST(SppGeometry, CentreChildKeepsTheParentDirection) {
  for (int f = 0; f < 20; ++f) {
    PatchId p = PatchId::FromFace(f);
    for (int l = 0; l < 4; ++l) {
      glm::dvec3 a = model::SppDirection(p), b = model::SppDirection(p.Child(0));
      EXPECT_LT(geometry::Angle(a, b), 1e-12) << "face " << f << " level " << l;
      p = p.Child(0);
    }
  }
}

TEST(SppBuild, FrameAxesAreOrthonormalAndRightHanded) {
  const Scene& s = testing::SceneTracer("torus").scene();
  for (int f = 0; f < 20; ++f) {
    glm::dvec3 d = model::SppDirection(PatchId::FromFace(f));
    model::SppFrame fr = SppFrameFor(s, d, 32);
    EXPECT_NEAR(glm::length(fr.axis_s), 1.0, 1e-12);
    EXPECT_NEAR(glm::dot(fr.axis_s, d), 0.0, 1e-12);
    EXPECT_LT(glm::length(glm::cross(fr.axis_s, fr.axis_t) - d), 1e-12);
    EXPECT_EQ(fr.width, 32u);
    EXPECT_GE(fr.width, fr.height);
    // Every vertex projects inside the image.
    for (const auto& p : s.positions) {
      double u = (glm::dot(p, fr.axis_s) - fr.s0) / fr.texel, v = (glm::dot(p, fr.axis_t) - fr.t0) / fr.texel;
      ASSERT_GE(u, 0);
      ASSERT_LE(u, fr.width);
      ASSERT_GE(v, 0);
      ASSERT_LE(v, fr.height);
    }
  }
}

TEST(SppBuild, UniformCountsAndHeader) {
  auto r = MustBuild("cube", Tiny(2, 16));
  EXPECT_EQ(r.report["kind"], "spp");
  EXPECT_EQ(r.report["pencils_per_level"], (std::vector<uint64_t>{20, 80, 320}));
  EXPECT_EQ(r.report["images"], 320u);  // 20 + 3 * (20 + 80)
  EXPECT_EQ(r.report["leaf_pencils"], 320u);
  EXPECT_EQ(r.report["bytes"]["file"], r.file.size());
  SppModel m = MustLoad(r.file);
  EXPECT_EQ(m.pencil_count(), 320u);
  EXPECT_EQ(m.LeafCount(), 320u);
  EXPECT_EQ(m.max_level(), 2);
  ASSERT_EQ(m.params().angular_bound_deg_size(), 3);
  EXPECT_NEAR(m.params().angular_bound_deg(2), 10.81, 0.01);
  // The centre child shows its parent's image.
  PatchId root = PatchId::FromFace(3);
  EXPECT_EQ(m.ImageOf(root.Child(0)), m.ImageOf(root));
  EXPECT_EQ(m.ImageOf(root.Child(0).Child(0)), m.ImageOf(root));
  EXPECT_NE(m.ImageOf(root.Child(1)), m.ImageOf(root));
  EXPECT_TRUE(m.IsSplit(root));
  EXPECT_FALSE(m.IsSplit(root.Child(1).Child(2)));
}

TEST(SppBuild, DeterministicAcrossThreadCounts) {
  auto o = Tiny(1, 20);
  o.threads = 1;
  auto a = MustBuild("spheres", o);
  o.threads = 2;
  auto b = MustBuild("spheres", o);
  o.threads = 5;
  auto c = MustBuild("spheres", o);
  EXPECT_EQ(a.file, b.file);
  EXPECT_EQ(a.file, c.file);
  o.adaptive = true;
  o.level = 3;
  o.max_pencils = 59;
  o.threads = 1;
  auto d = MustBuild("spheres", o);
  o.threads = 2;
  auto e = MustBuild("spheres", o);
  EXPECT_EQ(d.file, e.file);
}

TEST(SppBuild, AdaptiveRespectsTheBudget) {
  for (uint64_t budget : {20u, 21u, 41u, 100u}) {
    auto o = Tiny(3, 16);
    o.adaptive = true;
    o.max_pencils = budget;
    auto r = MustBuild("torus", o);
    uint64_t leaves = r.report["leaf_pencils"];
    EXPECT_LE(leaves, budget);
    EXPECT_GT(leaves + 3, budget) << "stopped early with room for another split";
    SppModel m = MustLoad(r.file);
    EXPECT_EQ(m.LeafCount(), leaves);
    EXPECT_EQ(m.pencil_count(), leaves);  // leaves == images: each split adds 3 of each
  }
}

TEST(SppBuild, ToleranceStopsSplitting) {
  auto o = Tiny(3, 16);
  o.adaptive = true;
  o.max_pencils = 2000;
  o.tolerance = 1e9;
  auto none = MustBuild("torus", o);
  EXPECT_EQ(none.report["leaf_pencils"], 20u);
  // A tolerance that level 1 or 2 reaches: every leaf is at or below it or at
  // the depth limit, and the budget is not used up.
  o.tolerance = 0.02;
  auto some = MustBuild("torus", o);
  uint64_t leaves = some.report["leaf_pencils"];
  EXPECT_GT(leaves, 20u);
  EXPECT_LT(leaves, 1280u);
  SppModel m = MustLoad(some.file);
  const auto& levels = m.params().level_errors();
  for (const auto& le : levels)
    if (le.level() < 3 && le.pencils() > 0) { EXPECT_LE(le.longitudinal_max(), 0.02) << "level " << le.level(); }
  // Tolerance 0: only the budget stops it.
  o.tolerance = 0;
  o.max_pencils = 80;
  auto all = MustBuild("torus", o);
  EXPECT_EQ(all.report["leaf_pencils"], 80u);
}

TEST(SppBuild, AdaptiveSplitsWhereTheErrorIs) {
  // The first split goes to the level-0 pencil with the largest error.
  auto o = Tiny(3, 16);
  o.adaptive = true;
  o.max_pencils = 23;
  auto r = MustBuild("spheres", o);
  SppModel m = MustLoad(r.file);
  int split = 0;
  for (int f = 0; f < 20; ++f) split += m.IsSplit(PatchId::FromFace(f));
  EXPECT_EQ(split, 1);
}

TEST(SppBuild, BadOptions) {
  auto o = Tiny();
  o.resolution = 0;
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "InvalidArgument: --resolution"));
  o.resolution = 100000;
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "--resolution"));
  o = Tiny();
  o.level = -1;
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "--level"));
  o.level = 99;
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "--level"));
  o = Tiny(8, 4096);
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "too large"));
  o = Tiny(1, 16, SppPlane::kMulti);
  o.layers = 1;
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "--layers"));
  o = Tiny();
  o.tolerance = std::nan("");
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "--tolerance"));
  o = Tiny();
  o.adaptive = true;
  o.max_pencils = 5;
  EXPECT_TRUE(Contains(ValidateSppOptions(o).ToString(), "--max-pencils"));
}

TEST(SppBuild, EmptySceneIsRefused) {
  Scene s;
  s.name = "empty";
  auto t = Tracer::Create(std::move(s));
  if (!t.ok()) {  // the tracer already refuses it, with a message
    EXPECT_FALSE(t.status().message().empty());
    return;
  }
  auto r = BuildSpp(**t, Tiny());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().ToString(), "InvalidArgument: scene 'empty' is empty: nothing to build an SPP model of");
}

TEST(SppBuild, EveryPlaneOptionRoundTrips) {
  for (SppPlane p : {SppPlane::kCenter, SppPlane::kFit, SppPlane::kDepth, SppPlane::kMulti}) {
    auto o = Tiny(1, 16, p);
    auto r = MustBuild("torus", o);
    SppModel m = MustLoad(r.file);
    ASSERT_EQ(m.pencil_count(), 80u) << model::SppPlaneName(p);
    EXPECT_EQ(m.plane(), p);
    EXPECT_EQ(m.has_depth(), p == SppPlane::kDepth || p == SppPlane::kMulti);
    EXPECT_EQ(m.pencil(0).layers.size(), p == SppPlane::kMulti ? 3u : 1u);
    bool tilted = false;
    for (const auto& pen : m.pencils()) tilted |= pen.layers[0].fit[1] != 0 || pen.layers[0].fit[2] != 0;
    EXPECT_EQ(tilted, p != SppPlane::kCenter) << model::SppPlaneName(p);
    if (m.has_depth()) {
      double e = m.params().depth_max_error();
      EXPECT_GT(e, 0);
      EXPECT_LT(e, 1e-4);
    }
  }
}

// ---- chunk codec ---------------------------------------------------------------

TEST(SppChunk, WarpedResidualIsLosslessAndSmaller) {
  auto o = Tiny(2, 32);
  auto with = MustBuild("torus", o);
  o.warp = false;
  auto without = MustBuild("torus", o);
  SppModel a = MustLoad(with.file), b = MustLoad(without.file);
  ASSERT_EQ(a.pencil_count(), b.pencil_count());
  for (size_t i = 0; i < a.pencil_count(); ++i) {
    ASSERT_EQ(a.pencil(i).id, b.pencil(i).id);
    ASSERT_EQ(a.pencil(i).layers[0].rgb, b.pencil(i).layers[0].rgb) << "pencil " << i;
    ASSERT_EQ(a.pencil(i).layers[0].stencil, b.pencil(i).layers[0].stencil);
  }
  EXPECT_GT(with.report["bytes"]["warp"]["residual_layers"].get<int>(), 0);
  EXPECT_LE(with.report["bytes"]["image_stored"].get<uint64_t>(), without.report["bytes"]["image_stored"].get<uint64_t>());
  EXPECT_LT(with.file.size(), without.file.size());
}

struct ChunkFixture : ::testing::Test {
  void SetUp() override {
    built = MustBuild("torus", Tiny(1, 20));
    auto r = codec::ModelReader::FromBytes(built.file, "t.lfm");
    ASSERT_TRUE(r.ok());
    reader = std::make_unique<codec::ModelReader>(std::move(r).value());
    // Chunk 20 is the first level-1 pencil.
    ASSERT_GT(reader->chunks().size(), 21u);
    info = reader->chunks()[20];
    ASSERT_EQ(info.level, 1u);
    raw = *reader->ReadChunk(20);
  }
  // A model holding the 20 roots (so level-1 chunks have their parents).
  SppModel Roots() {
    auto m = SppModel::FromHeader(reader->header_message());
    EXPECT_TRUE(m.ok());
    for (uint32_t i = 0; i < 20; ++i) EXPECT_TRUE(m->AddChunk(reader->chunks()[i], *reader->ReadChunk(i)).ok());
    return std::move(m).value();
  }
  std::string Add(std::vector<uint8_t> bytes) {
    SppModel m = Roots();
    return m.AddChunk(info, bytes).ToString();
  }
  SppBuildResult built;
  std::unique_ptr<codec::ModelReader> reader;
  codec::ChunkInfo info;
  std::vector<uint8_t> raw;
};

TEST_F(ChunkFixture, RoundTripAndPrefixes) {
  EXPECT_EQ(Add(raw), "OK");
  for (size_t n : {size_t{0}, size_t{1}, size_t{20}, size_t{21}, size_t{50}, reader->chunks().size()}) {
    SppModel m = MustLoad(built.file, n);
    EXPECT_EQ(m.pencil_count(), n);
    uint64_t leaves = m.LeafCount();
    if (n >= 20) { EXPECT_GE(leaves, 20u); }
  }
  // A prefix with only some children of a root: the root is drawn as a leaf.
  SppModel m = MustLoad(built.file, 21);
  PatchId first = PatchId(reader->chunks()[20].key).Parent();
  EXPECT_FALSE(m.IsSplit(first));
  EXPECT_EQ(m.Resolve(PatchId(reader->chunks()[20].key)), first);
}

TEST_F(ChunkFixture, TruncatedPayloads) {
  for (size_t cut : {size_t{0}, size_t{3}, size_t{10}, size_t{20}, size_t{60}, size_t{79}, raw.size() / 2, raw.size() - 1}) {
    std::vector<uint8_t> b(raw.begin(), raw.begin() + cut);
    std::string s = Add(b);
    EXPECT_TRUE(Contains(s, "Corruption: chunk 20: pencil")) << cut << ": " << s;
    EXPECT_TRUE(Contains(s, "truncated") || Contains(s, "image") || Contains(s, "depth") || Contains(s, "stencil"))
        << cut << ": " << s;
  }
  std::vector<uint8_t> b(raw.begin(), raw.begin() + 10);
  EXPECT_TRUE(Contains(Add(b), "truncated at pencil id (offset 8, need 8 bytes, 2 left)")) << Add(b);
}

TEST_F(ChunkFixture, CorruptedFields) {
  auto with = [&](size_t off, uint8_t v) {
    std::vector<uint8_t> b = raw;
    b[off] = v;
    return Add(b);
  };
  EXPECT_TRUE(Contains(with(0, 'X'), "bad chunk magic"));
  EXPECT_TRUE(Contains(with(4, 9), "unsupported chunk version 9"));
  EXPECT_TRUE(Contains(with(5, 2), "2 layers, the model has 1"));
  EXPECT_TRUE(Contains(with(6, 0), "depth flag disagrees"));
  EXPECT_TRUE(Contains(with(7, 1), "reserved byte is not zero"));
  EXPECT_TRUE(Contains(with(8, raw[8] ^ 0x40), "payload names pencil"));
  // axis x: make it 2.0 (f64 at offset 16: exponent bytes at 22..23)
  {
    std::vector<uint8_t> b = raw;
    double two = 2.0;
    std::memcpy(&b[16], &two, 8);
    EXPECT_TRUE(Contains(Add(b), "image axis is not a unit vector")) << Add(b);
    double nan = std::nan("");
    std::memcpy(&b[16], &nan, 8);
    EXPECT_TRUE(Contains(Add(b), "axis is not finite")) << Add(b);
  }
  {  // width (u32 at offset 64) huge
    std::vector<uint8_t> b = raw;
    b[64] = 0xff;
    b[65] = 0xff;
    b[66] = 0xff;
    EXPECT_TRUE(Contains(Add(b), "out of range (at most 22)")) << Add(b);
    b = raw;
    b[64] = b[65] = b[66] = b[67] = 0;
    EXPECT_TRUE(Contains(Add(b), "image size 0x")) << Add(b);
  }
  {  // trailing byte
    std::vector<uint8_t> b = raw;
    b.push_back(0);
    EXPECT_TRUE(Contains(Add(b), "1 trailing bytes")) << Add(b);
  }
  {  // a damaged byte inside the last (image) blob
    std::vector<uint8_t> b = raw;
    b[b.size() - 5] ^= 0x5a;
    std::string s = Add(b);
    EXPECT_TRUE(Contains(s, "Corruption: chunk 20: pencil")) << s;
    EXPECT_TRUE(Contains(s, "layer 0: image")) << s;
  }
}

TEST_F(ChunkFixture, OrderAndKeys) {
  auto m = SppModel::FromHeader(reader->header_message());
  ASSERT_TRUE(m.ok());
  std::string orphan = m->AddChunk(info, raw).ToString();
  EXPECT_TRUE(Contains(orphan, "InvalidArgument: chunk 20: pencil")) << orphan;
  EXPECT_TRUE(Contains(orphan, "arrived before its parent")) << orphan;
  SppModel r = Roots();
  EXPECT_TRUE(r.AddChunk(info, raw).ok());
  EXPECT_TRUE(Contains(r.AddChunk(info, raw).ToString(), "received twice"));
  codec::ChunkInfo bad = info;
  bad.key = PatchId(info.key).Parent().Child(0).id();
  EXPECT_TRUE(Contains(r.AddChunk(bad, raw).ToString(), "a centre child has no image"));
  bad = info;
  bad.level = 2;
  EXPECT_TRUE(Contains(r.AddChunk(bad, raw).ToString(), "level 2 disagrees with pencil level 1"));
  bad = info;
  bad.key = PatchId::FromFace(25).id();
  EXPECT_TRUE(Contains(r.AddChunk(bad, raw).ToString(), "is not an SPP pencil id"));
  bad.key = PatchId::None().id();
  EXPECT_TRUE(Contains(r.AddChunk(bad, raw).ToString(), "is not an SPP pencil id"));
}

TEST_F(ChunkFixture, ResidualNeedsAParent) {
  // Find a residual-coded level-1 chunk and decode it without a parent.
  for (size_t i = 20; i < reader->chunks().size(); ++i) {
    auto b = *reader->ReadChunk(static_cast<uint32_t>(i));
    auto p = model::DecodeSppChunk(b, PatchId(reader->chunks()[i].key), 1, true, 22, nullptr);
    if (p.ok()) continue;  // predictive-coded: no parent needed
    EXPECT_TRUE(Contains(p.status().ToString(), "residual-coded image but no parent image")) << p.status().ToString();
    return;
  }
  GTEST_SKIP() << "no residual-coded chunk in this tiny model";
}

TEST(SppHeader, BadHeaders) {
  std::vector<uint8_t> junk = {0xff, 0xff, 0xff};
  EXPECT_EQ(SppModel::FromHeader(junk).status().ToString(), "Corruption: SPP model header does not parse");
  // FromHeader's error for the serialized header `h`.
  auto error_of = [](const model::ModelHeader& h) {
    const std::string s = h.SerializeAsString();
    return SppModel::FromHeader({reinterpret_cast<const uint8_t*>(s.data()), s.size()}).status().ToString();
  };
  model::ModelHeader h;
  h.set_kind(model::MODEL_KIND_TWO_SPHERE);
  EXPECT_EQ(error_of(h), "InvalidArgument: not an SPP model (kind 1)");
  h.set_kind(model::MODEL_KIND_SPHERE_PLANE);
  model::SppParams p;
  p.set_format_version(1);
  p.set_plane(model::SPP_PLANE_DEPTH);
  p.set_layers(1);
  p.set_resolution(0);
  h.set_params(p.SerializeAsString());
  EXPECT_EQ(error_of(h), "Corruption: SPP resolution 0 out of range");
  p.set_resolution(16);
  p.set_layers(99);
  h.set_params(p.SerializeAsString());
  EXPECT_EQ(error_of(h), "Corruption: SPP layer count 99 out of range");
}

// ---- command lines ---------------------------------------------------------------

std::string RunCmd(const std::string& cmd, int* rc) {
  auto r = lf::testing::RunShell(cmd);
  *rc = r.rc;
  return r.out;
}

TEST(SppCli, BuildInfoRender) {
  std::string dir = ::testing::TempDir();
  std::string m = dir + "/spp_cli.lfm";
  int rc;
  std::string out = RunCmd(std::string(LFBUILD_PATH) + " spp --scene cube --level 1 --resolution 16 --quiet --json -o " + m, &rc);
  ASSERT_EQ(rc, 0) << out;
  auto j = nlohmann::json::parse(out);
  for (const char* key : {"kind", "pencils_per_level", "images", "build_seconds", "bytes"}) EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["kind"], "spp");
  EXPECT_TRUE(j["bytes"].contains("raw"));
  EXPECT_TRUE(j["bytes"].contains("file"));
  EXPECT_TRUE(j["bytes"].contains("image_predictive"));
  EXPECT_TRUE(j["bytes"]["warp"].contains("saved"));
  out = RunCmd(std::string(LFTOOL_PATH) + " model info " + m + " --json", &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(Contains(out, "angular_bound_deg")) << out;
  EXPECT_TRUE(Contains(out, "longitudinal_mean")) << out;
  EXPECT_TRUE(Contains(out, "\"colour\": \"lossless\"")) << out;
  // The text form: the per-level error table (level 1 holds every leaf).
  out = RunCmd(std::string(LFTOOL_PATH) + " model info " + m, &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(Contains(out, "colour      lossless")) << out;
  EXPECT_TRUE(Contains(out, "errors      level  leaf pencils  angular bound")) << out;
  EXPECT_TRUE(Contains(out, "    0             0     37.377 deg")) << out;
  EXPECT_TRUE(Contains(out, "    1            80     20.905 deg")) << out;
  std::string png = dir + "/spp_cli.png";
  out = RunCmd(std::string(LFTOOL_PATH) + " render --model " + m +
                " --kernel linear-small --depth-correct --tmax 32 --tmin 1 --level 1 --width 40 --height 30 --json --out " + png,
            &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(Contains(out, "\"kernel\":\"linear-small\"")) << out;
}

TEST(SppCli, BadInput) {
  std::string m = ::testing::TempDir() + "/spp_bad.lfm";
  std::remove(m.c_str());
  int rc;
  std::string out = RunCmd(std::string(LFBUILD_PATH) + " spp --scene cube --resolution 0 --quiet -o " + m, &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_TRUE(Contains(out, "--resolution must be in 4..4096")) << out;
  out = RunCmd(std::string(LFBUILD_PATH) + " spp --scene cube --plane fit --layers 3 --quiet -o " + m, &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_TRUE(Contains(out, "--layers needs --plane multi")) << out;
  out = RunCmd(std::string(LFBUILD_PATH) + " spp --scene cube --plane sideways --quiet -o " + m, &rc);
  EXPECT_EQ(rc, 2) << out;
  out = RunCmd(std::string(LFBUILD_PATH) + " spp --scene no_such_scene --quiet -o " + m, &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_TRUE(Contains(out, "NotFound")) << out;
  out = RunCmd(std::string(LFBUILD_PATH) + " spp --scene cube --max-pencils 50 --quiet -o " + m, &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_TRUE(Contains(out, "need --adaptive")) << out;
  std::ifstream f(m);
  EXPECT_FALSE(f.good()) << "a failed build left a file";
  // A damaged chunk is refused by the renderer, naming it.
  auto r = MustBuild("cube", Tiny(1, 16));
  std::vector<uint8_t> bad = r.file;
  bad[bad.size() - 7] ^= 0xff;
  ASSERT_TRUE(WriteFileAtomic(m, bad).ok());
  out = RunCmd(std::string(LFTOOL_PATH) + " render --model " + m + " --width 8 --height 8 --out " + m + ".png", &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_TRUE(Contains(out, "Corruption")) << out;
  EXPECT_TRUE(Contains(out, "chunk")) << out;
}

// ---- The stencil: predicted from the parent's warped coverage -------------

struct StencilFixture : ::testing::Test {
  void SetUp() override {
    auto o = Tiny(1, 24);
    o.depth_max_error = 2;  // children predicted from the decoded parent
    built = MustBuild("torus", o);
    auto r = codec::ModelReader::FromBytes(built.file, "t.lfm");
    ASSERT_TRUE(r.ok());
    reader = std::make_unique<codec::ModelReader>(std::move(r).value());
    model = std::make_unique<SppModel>(MustLoad(built.file));
    raw = *reader->ReadChunk(20);  // the first child
    id = PatchId(reader->chunks()[20].key);
    parent = &model->pencil(static_cast<size_t>(model->ImageOf(id.Parent())));
  }
  StatusOr<model::SppPencil> Decode(const std::vector<uint8_t>& chunk, const model::SppPencil* p) const {
    return model::DecodeSppChunk(chunk, id, 1, true, 26, p);
  }
  std::string Prefix() const { return "Corruption: pencil " + std::to_string(id.id()) + " (level 1): layer 0: "; }
  SppBuildResult built;
  std::unique_ptr<codec::ModelReader> reader;
  std::unique_ptr<SppModel> model;
  std::vector<uint8_t> raw;
  PatchId id;
  const model::SppPencil* parent = nullptr;
};

// Roots are coded on their own, children from the parent's warped coverage;
// a predicted stencil needs its parent.
TEST_F(StencilFixture, ChildrenArePredictedFromTheirParent) {
  const auto root = *reader->ReadChunk(0);
  EXPECT_EQ(StencilBlob(root)[1], 13);
  EXPECT_FALSE(codec::StencilBlobPredicted(StencilBlob(root)));
  EXPECT_EQ(StencilBlob(raw)[1], 13);
  EXPECT_TRUE(codec::StencilBlobPredicted(StencilBlob(raw)));
  auto good = Decode(raw, parent);
  ASSERT_TRUE(good.ok()) << good.status().ToString();
  EXPECT_EQ(good->layers[0].stencil, model->pencil(20).layers[0].stencil);
  EXPECT_EQ(Decode(raw, nullptr).status().ToString(),
            Prefix() + "warp-predicted stencil but no parent stencil to predict from");
  // Against a parent whose depth differs the coverage differs: the stencil
  // decodes to something else or is refused, never crashes.
  model::SppPencil moved = *parent;
  for (float& z : moved.layers[0].depth) z += 0.3f;
  auto wrong = Decode(raw, &moved);
  EXPECT_TRUE(!wrong.ok() || wrong->layers[0].stencil != good->layers[0].stencil);
  // The predicted stencils are smaller than the old coding of the same masks.
  size_t predicted = 0, old = 0;
  for (size_t i = 20; i < reader->chunks().size(); ++i) {
    predicted += StencilBlob(*reader->ReadChunk(static_cast<uint32_t>(i))).size();
    const auto& p = model->pencil(i);
    old += codec::EncodeStencilRange(p.layers[0].stencil.data(), p.frame.width, p.frame.height)->size();
  }
  EXPECT_LT(predicted, old);
}

// Chunks with the older stencil codings (type 10 range coded, type 3 packed)
// and the unpredicted type 13 decode to the same pencil; a type-10 child whose
// depth is warp-predicted then names the depth as what lacks its parent.
TEST_F(StencilFixture, OldStencilCodingsStillDecode) {
  auto good = Decode(raw, parent);
  ASSERT_TRUE(good.ok());
  const auto& l = good->layers[0];
  const uint32_t w = good->frame.width, h = good->frame.height;
  for (auto blob : {*codec::EncodeStencilRange(l.stencil.data(), w, h), *codec::EncodeStencil(l.stencil.data(), w, h),
                    *codec::EncodeStencilPredicted(l.stencil.data(), nullptr, w, h)}) {
    const auto chunk = WithStencil(raw, blob);
    auto d = Decode(chunk, parent);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    EXPECT_EQ(d->layers[0].stencil, l.stencil);
    EXPECT_EQ(d->layers[0].depth, l.depth);
    EXPECT_EQ(d->layers[0].rgb, l.rgb);
    EXPECT_EQ(Decode(chunk, nullptr).status().ToString(),
              Prefix() + "warp-predicted depth but no parent depth to predict from");
  }
  // The committed file of an earlier build holds type-10 stencils.
  auto bytes = ReadFileBytes(std::string(LF_MODEL_TEST_DATA) + "/spp_v2_target.lfm");
  ASSERT_TRUE(bytes.ok());
  auto r = codec::ModelReader::FromBytes(*bytes, "v2");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(StencilBlob(*r->ReadChunk(40))[1], 10);
  EXPECT_EQ(MustLoad(*bytes).pencil_count(), 80u);
}

// A predicted stencil blob cut short, grown, flagged or flipped inside a chunk:
// errors name the pencil, the layer and the stencil.
TEST_F(StencilFixture, BadStencilBlobs) {
  const std::vector<uint8_t> blob(StencilBlob(raw).begin(), StencilBlob(raw).end());
  for (size_t cut : {size_t{0}, size_t{10}, size_t{17}, blob.size() - 1}) {
    std::vector<uint8_t> b(blob.begin(), blob.begin() + cut);
    std::string s = Decode(WithStencil(raw, b), parent).status().ToString();
    EXPECT_TRUE(Contains(s, Prefix() + "stencil: ")) << cut << ": " << s;
  }
  auto longer = blob;
  longer.insert(longer.end(), {0, 0, 0});
  EXPECT_TRUE(Contains(Decode(WithStencil(raw, longer), parent).status().ToString(),
                       Prefix() + "stencil: stencil blob: the coded bits end"));
  auto flags = blob;
  flags[codec::kImageBlobHeaderSize] = 2;
  EXPECT_EQ(Decode(WithStencil(raw, flags), parent).status().ToString(),
            Prefix() + "stencil: stencil blob: unknown flags 2");
  for (size_t at = codec::kImageBlobHeaderSize + 1; at < blob.size(); ++at) {
    auto flip = blob;
    flip[at] ^= 0x5a;
    auto d = Decode(WithStencil(raw, flip), parent);
    if (d.ok()) {
      for (uint8_t v : d->layers[0].stencil) ASSERT_LE(v, 1);
    } else {
      EXPECT_EQ(d.status().code(), Status::Code::kCorruption);
    }
  }
}

// A lossless build's parent is not the decoded one (its depth is quantised
// on the way): its children's stencils are not predicted. Without depth the
// proxy plane is exact, so they are.
TEST(SppStencil, PredictedOnlyFromTheDecodersParent) {
  for (SppPlane plane : {SppPlane::kDepth, SppPlane::kCenter}) {
    auto built = MustBuild("torus", Tiny(1, 24, plane));
    auto r = codec::ModelReader::FromBytes(built.file, "t.lfm");
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(codec::StencilBlobPredicted(StencilBlob(*r->ReadChunk(20))), plane == SppPlane::kCenter);
    EXPECT_EQ(MustLoad(built.file).pencil_count(), 80u);
  }
}

}  // namespace
}  // namespace lf
