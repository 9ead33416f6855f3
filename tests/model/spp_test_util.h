// Shared helpers of the SPP tests: tiny models of built-in scenes, built once
// per process and cached.
#pragma once

#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/acquire/build_spp.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/model_file.h"
#include "common/model/spp_model.h"

namespace lf::testing {

inline const Tracer& SceneTracer(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Tracer>> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return *it->second;
  auto scene = LoadScene(name);
  EXPECT_TRUE(scene.ok()) << scene.status().ToString();
  auto t = Tracer::Create(std::move(scene).value());
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  return *(cache[name] = std::move(t).value());
}

inline SppBuildOptions Tiny(int level = 1, int resolution = 24, model::SppPlane plane = model::SppPlane::kDepth) {
  SppBuildOptions o;
  o.level = level;
  o.resolution = resolution;
  o.plane = plane;
  o.zstd_level = 3;
  o.scene = "test";
  return o;
}

inline SppBuildResult MustBuild(const std::string& scene, const SppBuildOptions& o) {
  auto r = BuildSpp(SceneTracer(scene), o);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? std::move(r).value() : SppBuildResult{};
}

// The builder's error for `o` ("" for a build that succeeds).
inline std::string BuildError(const std::string& scene, const SppBuildOptions& o) {
  auto r = BuildSpp(SceneTracer(scene), o);
  return r.ok() ? std::string() : r.status().ToString();
}

// Builds `o` with `threads_a` and with `threads_b` worker threads, expects the
// same bytes, and returns the first build.
inline SppBuildResult MustBuildSameAcrossThreads(const std::string& scene, SppBuildOptions o, int threads_a,
                                                  int threads_b) {
  o.threads = threads_a;
  SppBuildResult a = MustBuild(scene, o);
  o.threads = threads_b;
  EXPECT_FALSE(a.file.empty());
  EXPECT_EQ(a.file, MustBuild(scene, o).file) << threads_a << " and " << threads_b << " threads";
  return a;
}

inline model::SppModel MustLoad(const std::vector<uint8_t>& file, size_t max_chunks = SIZE_MAX) {
  auto r = codec::ModelReader::FromBytes(file, "test.lfm");
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  auto m = model::SppModel::FromReader(*r, max_chunks);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return std::move(m).value();
}

// `scene` built with `o`, then again after `code(o)` sets a coding on `o`
// (lossy colour, bounded depth, a rate target; `o` keeps it); both files loaded.
struct LosslessAndCoded {
  SppBuildResult lossless, coded;
  model::SppModel a, b;  // loaded from lossless.file and coded.file
};
template <class Code>
LosslessAndCoded MustBuildLosslessAndCoded(const std::string& scene, SppBuildOptions& o, Code code) {
  SppBuildResult lossless = MustBuild(scene, o);
  code(o);
  SppBuildResult coded = MustBuild(scene, o);
  model::SppModel a = MustLoad(lossless.file), b = MustLoad(coded.file);
  return {std::move(lossless), std::move(coded), std::move(a), std::move(b)};
}

// The offset of layer 0's stencil blob length in a chunk: the fixed part, the
// layer's z_start and fit (32 bytes) and its image coding byte.
constexpr size_t kStencilAt = model::kSppChunkFixedSize + 32 + 1;

inline std::span<const uint8_t> StencilBlob(const std::vector<uint8_t>& chunk) {
  const uint32_t n = chunk[kStencilAt] | chunk[kStencilAt + 1] << 8 | chunk[kStencilAt + 2] << 16 |
                     uint32_t{chunk[kStencilAt + 3]} << 24;
  return std::span<const uint8_t>(chunk.data() + kStencilAt + 4, n);
}

// The chunk with layer 0's stencil blob replaced.
inline std::vector<uint8_t> WithStencil(const std::vector<uint8_t>& chunk, const std::vector<uint8_t>& blob) {
  const size_t old = StencilBlob(chunk).size();
  std::vector<uint8_t> out(chunk.begin(), chunk.begin() + kStencilAt);
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(blob.size() >> (8 * i)));
  out.insert(out.end(), blob.begin(), blob.end());
  out.insert(out.end(), chunk.begin() + kStencilAt + 4 + old, chunk.end());
  return out;
}

}  // namespace lf::testing
