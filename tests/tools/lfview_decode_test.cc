// The model views' decode worker (client/lfview/decode_worker.h): chunks fed
// into a PartialModel in batches, as a stream brings them, are decoded off the
// calling thread, and the final, fully decoded frame is bit-identical to the
// synchronous path's (--sync-decode). CPU drawing, so no GL is needed. Models:
// the lfview integration test's (a 2SP and an SPP torus, built by lfbuild).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "client/lfview/model_view.h"
#include "client/lib/partial_model.h"
#include "common/codec/model_file.h"
#include "common/model/two_sphere.h"
#include "common/render/render_2sp.h"
#include "common/util/checksum.h"
#include "tests/server/test_support.h"

namespace lf::view {
namespace {

namespace fs = std::filesystem;

int Shell(const std::string& cmd) { return std::system(cmd.c_str()); }

class DecodeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::string m = LFVIEW_TEST_MODELS;
    fs::create_directories(m);
    // The same commands (and files) as lfview_integration_test.
    if (!fs::exists(m + "/t2.lfm")) {
      ASSERT_EQ(Shell(std::string(LFBUILD_BIN) + " 2sp --scene torus --max-level 2 --rays-per-pair 1 --codebook 64 "
                    "--zstd-level 3 --quiet -o " + m + "/t2.lfm.tmp" + std::to_string(getpid()) + " && mv " + m +
                    "/t2.lfm.tmp" + std::to_string(getpid()) + " " + m + "/t2.lfm"),
                0);
    }
    if (!fs::exists(m + "/tp.lfm")) {
      ASSERT_EQ(Shell(std::string(LFBUILD_BIN) + " spp --scene torus --level 2 --resolution 32 --zstd-level 3 --quiet -o " +
                    m + "/tp.lfm.tmp" + std::to_string(getpid()) + " && mv " + m + "/tp.lfm.tmp" +
                    std::to_string(getpid()) + " " + m + "/tp.lfm"),
                0);
    }
  }

  static codec::ModelReader Open(const std::string& name) {
    auto r = codec::ModelReader::Open(std::string(LFVIEW_TEST_MODELS) + "/" + name);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return std::move(r).value();
  }

  static std::shared_ptr<client::PartialModel> Start(const codec::ModelReader& r) {
    proto::StreamStart s;
    s.set_stream_id(1);
    s.set_model("m");
    s.set_kind(r.kind() == codec::ModelKind::kSpherePlane ? proto::MODEL_KIND_SPHERE_PLANE
                                                           : proto::MODEL_KIND_TWO_SPHERE);
    auto h = r.header_message();
    s.set_header(h.data(), h.size());
    s.set_chunk_count(static_cast<uint32_t>(r.chunks().size()));
    uint32_t levels = 0;
    for (const auto& c : r.chunks()) levels = std::max(levels, c.level + 1);
    std::vector<uint32_t> per(levels, 0);
    for (const auto& c : r.chunks()) ++per[c.level];
    for (uint32_t n : per) s.add_chunks_per_level(n);
    s.set_max_level(levels - 1);
    auto pm = client::PartialModel::Create(s);
    EXPECT_TRUE(pm.ok()) << pm.status().ToString();
    return *pm;
  }

  static proto::Chunk Wire(const codec::ModelReader& r, uint32_t i) { return lf::testing::WireChunk(r, i); }

  static Camera Cam() {
    Camera c;
    c.eye = {1.6, 1.1, 2.2};
    c.width = 96;
    c.height = 80;
    return c;
  }

  // Updates until the view has decoded every chunk handed over (bounded).
  static void Settle(ModelView* v, const client::PartialModel& pm, bool done) {
    auto t0 = std::chrono::steady_clock::now();
    for (;;) {
      auto u = v->Update(pm, pm.chunk_count(), done);
      ASSERT_TRUE(u.ok()) << u.status().ToString();
      if (!v->decoding()) return;
      ASSERT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(60)) << "the decode worker never finished";
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }

  static Image Draw(ModelView* v) {
    Image img;
    DrawResult dr;
    Status s = v->Draw(v->max_depth(), Cam(), false, nullptr, &img, &dr);
    EXPECT_TRUE(s.ok()) << s.ToString();
    return img;
  }

  // Streams `file` into a view chunk batch by chunk batch (drawing whenever
  // it is drawable, as the viewer does), then settles; returns the last frame.
  static Image Stream(const std::string& file, bool spp, bool sync, const std::string& kernel, bool dc,
                      int batches, int* frames_while_decoding) {
    codec::ModelReader r = Open(file);
    auto pm = Start(r);
    std::unique_ptr<ModelView> v = spp ? MakeSppView(2, sync) : MakeTwoSphereView(2, sync);
    EXPECT_TRUE(v->SetKernel(kernel).ok());
    // The worker decodes the pencils facing the eye first (a different
    // insertion order than the synchronous path's index order).
    v->set_decode_eye(Cam().eye);
    const uint32_t n = static_cast<uint32_t>(r.chunks().size());
    for (int b = 0; b < batches; ++b) {
      for (uint32_t i = n * b / batches; i < n * (b + 1) / batches; ++i) EXPECT_TRUE(pm->Insert(Wire(r, i)).ok());
      auto u = v->Update(*pm, n, b + 1 == batches);
      EXPECT_TRUE(u.ok()) << u.status().ToString();
      if (sync) {
        EXPECT_FALSE(v->decoding()) << "a synchronous view decodes inside Update";
      }
      if (dc) v->set_depth_correction(true);
      if (v->ready()) {
        if (frames_while_decoding && v->decoding()) ++*frames_while_decoding;
        (void)Draw(v.get());
      }
    }
    Settle(v.get(), *pm, true);
    if (dc) {
      v->set_depth_correction(true);
      EXPECT_TRUE(v->depth_correction());
    }
    EXPECT_TRUE(v->ready());
    return Draw(v.get());
  }
};

void ExpectIdentical(const Image& a, const Image& b) {
  ASSERT_EQ(a.width, b.width);
  ASSERT_EQ(a.height, b.height);
  ASSERT_FALSE(a.rgb.empty());
  size_t diff = 0;
  for (size_t i = 0; i < a.rgb.size(); ++i) diff += a.rgb[i] != b.rgb[i];
  EXPECT_EQ(diff, 0u) << "samples differing between the synchronous and the worker's final frame";
}

TEST_F(DecodeTest, SppWorkerFinalFrameIsBitIdenticalToSynchronous) {
  for (const char* kernel : {"constant", "linear-large"}) {
    for (bool dc : {false, true}) {
      SCOPED_TRACE(std::string(kernel) + (dc ? " + depth correction" : ""));
      Image sync = Stream("tp.lfm", true, true, kernel, dc, 1, nullptr);
      Image async_one = Stream("tp.lfm", true, false, kernel, dc, 1, nullptr);
      Image async_batches = Stream("tp.lfm", true, false, kernel, dc, 7, nullptr);
      ExpectIdentical(sync, async_one);
      ExpectIdentical(sync, async_batches);
      // Something was drawn: not a background-only frame.
      double lo = 1e9, hi = -1e9;
      for (float x : sync.rgb) lo = std::min<double>(lo, x), hi = std::max<double>(hi, x);
      EXPECT_GT(hi - lo, 0.1);
    }
  }
}

TEST_F(DecodeTest, TwoSphereWorkerFinalFrameIsBitIdenticalToSynchronous) {
  for (const char* kernel : {"constant", "linear"}) {
    SCOPED_TRACE(kernel);
    Image sync = Stream("t2.lfm", false, true, kernel, false, 1, nullptr);
    ExpectIdentical(sync, Stream("t2.lfm", false, false, kernel, false, 1, nullptr));
    ExpectIdentical(sync, Stream("t2.lfm", false, false, kernel, false, 5, nullptr));
  }
}

// The 2SP view decodes each completed level onto the levels it already has
// (model::ExtendTwoSphereChunks) and its renderers share one locator built
// before any chunk: after each level, with the worker and synchronously,
// its frame equals a full rebuild from all chunks held rendered on its own.
TEST_F(DecodeTest, TwoSphereIncrementalLevelsDrawTheFullRebuildsFrame) {
  codec::ModelReader r = Open("t2.lfm");
  uint32_t levels = 0;
  for (const auto& c : r.chunks()) levels = std::max(levels, c.level + 1);
  ASSERT_GE(levels, 3u);
  for (bool sync : {false, true})
    for (int locator_level : {-1, static_cast<int>(levels) - 1})
      for (const char* kernel : {"constant", "linear"}) {
        SCOPED_TRACE(std::string(sync ? "sync " : "worker ") + kernel + " locator " + std::to_string(locator_level));
        auto pm = Start(r);
        auto v = MakeTwoSphereView(2, sync, locator_level);
        ASSERT_TRUE(v->SetKernel(kernel).ok());
        std::vector<model::RawChunk> held;
        for (uint32_t l = 0; l < levels; ++l) {
          for (const auto& c : r.chunks()) {
            if (c.level != l) continue;
            ASSERT_TRUE(pm->Insert(Wire(r, c.index)).ok());
            auto raw = r.ReadChunk(c.index);
            ASSERT_TRUE(raw.ok());
            held.push_back({c, std::move(raw).value()});
          }
          Settle(v.get(), *pm, l + 1 == levels);
          ASSERT_TRUE(v->ready());
          ASSERT_EQ(v->max_depth(), static_cast<double>(l));
          auto full = model::DecodeTwoSphereChunks(r.header_message(), held);
          ASSERT_TRUE(full.ok()) << full.status().ToString();
          TwoSphereRenderer renderer(*full);
          TwoSphereRenderOptions o;
          o.kernel = std::string(kernel) == "linear" ? TwoSphereKernel::kLinear : TwoSphereKernel::kConstant;
          o.levels = static_cast<int>(l) + 1;
          Image want = renderer.Render(Cam(), o);
          ExpectIdentical(want, Draw(v.get()));
        }
      }
}

// Level by level (the progressive policies): with the whole stream handed
// over at once, the worker's jobs take one level each, so every level is drawn
// before the next is decoded; the last frame is the full decode's. A
// synchronous view decodes them all within one Update (it never lags).
TEST_F(DecodeTest, TwoSphereLevelByLevelDrawsEachLevelFirst) {
  codec::ModelReader r = Open("t2.lfm");
  uint32_t levels = 0;
  for (const auto& c : r.chunks()) levels = std::max(levels, c.level + 1);
  ASSERT_GE(levels, 3u);
  auto pm = Start(r);
  std::vector<model::RawChunk> all;
  for (const auto& c : r.chunks()) {
    ASSERT_TRUE(pm->Insert(Wire(r, c.index)).ok());
    auto raw = r.ReadChunk(c.index);
    ASSERT_TRUE(raw.ok());
    all.push_back({c, std::move(raw).value()});
  }
  auto full = model::DecodeTwoSphereChunks(r.header_message(), all);
  ASSERT_TRUE(full.ok());
  const Image want = TwoSphereRenderer(*full).Render(Cam(), {});
  for (bool sync : {false, true})
    for (bool by_level : {true, false}) {
      SCOPED_TRACE(std::string(sync ? "sync " : "worker ") + (by_level ? "level by level" : "all at once"));
      auto v = MakeTwoSphereView(2, sync, -1);
      v->set_level_by_level(by_level);
      std::vector<double> depths;  // the drawn model's depth after each Update that changed it
      auto t0 = std::chrono::steady_clock::now();
      for (;;) {
        auto u = v->Update(*pm, pm->chunk_count(), true);
        ASSERT_TRUE(u.ok()) << u.status().ToString();
        if (*u) depths.push_back(v->max_depth());
        if (!v->decoding()) break;
        ASSERT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(60));
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      std::vector<double> each_level;
      for (uint32_t l = 0; l < levels; ++l) each_level.push_back(l);
      if (by_level && !sync) {
        EXPECT_EQ(depths, each_level);
      } else {
        EXPECT_EQ(depths, std::vector<double>{levels - 1.0});
      }
      ExpectIdentical(want, Draw(v.get()));
    }
}

TEST_F(DecodeTest, UpdateReturnsBeforeTheWorkerHasDecoded) {
  // The whole SPP model handed over at once: the first Update only posts the
  // job, so the view is still decoding right after it (a synchronous view
  // never is).
  codec::ModelReader r = Open("tp.lfm");
  auto pm = Start(r);
  for (uint32_t i = 0; i < r.chunks().size(); ++i) ASSERT_TRUE(pm->Insert(Wire(r, i)).ok());
  auto v = MakeSppView(2, false);
  auto u = v->Update(*pm, pm->chunk_count(), true);
  ASSERT_TRUE(u.ok()) << u.status().ToString();
  EXPECT_FALSE(*u) << "nothing decoded can be drawn yet";
  EXPECT_TRUE(v->decoding());
  Settle(v.get(), *pm, true);
  EXPECT_FALSE(v->decoding());
  EXPECT_EQ(v->max_depth(), 2.0);
}

TEST_F(DecodeTest, CorruptChunkFromTheWorkerIsReportedByUpdate) {
  // A chunk whose CRC is right but whose payload is not an SPP pencil: the
  // PartialModel takes it, the worker's decode fails, and a later Update
  // returns the Corruption naming the chunk.
  for (bool sync : {true, false}) {
    SCOPED_TRACE(sync ? "synchronous" : "worker");
    codec::ModelReader r = Open("tp.lfm");
    auto pm = Start(r);
    proto::Chunk c = Wire(r, 0);
    std::string junk(64, '\x5a');
    c.set_compression(0);
    c.set_raw_size(junk.size());
    c.set_crc32c(Crc32c(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(junk.data()), junk.size())));
    c.set_data(junk);
    ASSERT_TRUE(pm->Insert(c).ok());
    auto v = MakeSppView(2, sync);
    Status last;
    auto t0 = std::chrono::steady_clock::now();
    while (last.ok() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30)) {
      auto u = v->Update(*pm, pm->chunk_count(), false);
      if (!u.ok()) last = u.status();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    EXPECT_EQ(last.code(), Status::Code::kCorruption) << last.ToString();
    EXPECT_NE(last.ToString().find("chunk 0"), std::string::npos) << last.ToString();
  }
}

TEST_F(DecodeTest, ViewDestroyedWhileDecodingStopsCleanly) {
  codec::ModelReader r = Open("tp.lfm");
  auto pm = Start(r);
  for (uint32_t i = 0; i < r.chunks().size(); ++i) ASSERT_TRUE(pm->Insert(Wire(r, i)).ok());
  for (int k = 0; k < 3; ++k) {
    auto v = MakeSppView(2, false);
    ASSERT_TRUE(v->Update(*pm, pm->chunk_count(), true).ok());
    auto t = MakeTwoSphereView(2, false);
    (void)t;
    // A 2SP view destroyed while its locator thread still builds the tables.
    auto u = MakeTwoSphereView(2, false, 3);
    EXPECT_FALSE(u->ready());
  }  // destroyed with the job running or queued: joins, no use after free (ASan/TSan builds)
}

}  // namespace
}  // namespace lf::view
