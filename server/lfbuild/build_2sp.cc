// lfbuild 2sp: builds a two-sphere light-field model (common/acquire/build_2sp.h)
// and writes it as a model file (common/model/TWO_SPHERE_FORMAT.md).
//
//   lfbuild 2sp --scene spheres --max-level 3 -o spheres.lfm --json
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "common/acquire/build_2sp.h"
#include "common/acquire/build_part.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/model_file.h"
#include "common/model/two_sphere.h"
#include "common/util/flags.h"
#include "common/util/log.h"
#include "common/util/parallel.h"
#include "server/lfbuild/commands.h"
#include "server/lfbuild/shard.h"

namespace lf::build {
namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "lfbuild 2sp: %s\n", s.ToString().c_str());
  return 1;
}

// The output's directory must exist and be writable (checked before the build).
Status CheckWritable(const std::string& out) {
  std::filesystem::path p(out);
  if (p.filename().empty()) return Status::InvalidArgument("-o " + out + ": not a file name");
  std::filesystem::path dir = p.parent_path().empty() ? std::filesystem::path(".") : p.parent_path();
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    return Status::IOError("-o " + out + ": directory " + dir.string() + " does not exist");
  if (::access(dir.c_str(), W_OK) != 0) return Status::IOError("-o " + out + ": directory " + dir.string() + " is not writable");
  if (std::filesystem::is_directory(p, ec)) return Status::IOError("-o " + out + ": is a directory");
  return Status::Ok();
}

// The flags of `lfbuild 2sp`, checked.
struct Args {
  std::string scene_name, out;
  TwoSphereBuildOptions bo;
  int codebook = 4096, display_size = 0, zstd_level = 19;
  bool json = false, sharded = false;
  ShardSpec shard;
};

int Usage(const std::string& m) {
  std::fprintf(stderr, "lfbuild 2sp: %s\n", m.c_str());
  return 2;
}

// Parses and checks the flags into *a: -1 to go on, else the exit code.
int ParseArgs(int argc, char** argv, bool merged, Args* a) {
  Flags flags("lfbuild 2sp",
              "Builds a two-sphere (2SP) light field of a scene: one tree of patch pairs per\n"
              "ordered pair of the 60 top-level patches, refined where the children's\n"
              "weighted-YUV variance exceeds --threshold, coded with hierarchical 4x4 VQ and\n"
              "zstd chunks (common/model/TWO_SPHERE_FORMAT.md).");
  TwoSphereBuildOptions& bo = a->bo;
  double threshold = bo.threshold;
  int64_t rays = bo.rays_per_pair;
  uint64_t seed = bo.seed;
  bool no_cull = false, quiet = false;
  std::string shard_text;
  flags.Add("--scene", &a->scene_name, "a mesh file or a built-in scene (lfbuild --list-scenes)");
  flags.Add("-o,--out", &a->out, "output model file (.lfm), written atomically");
  flags.Add("--max-level", &bo.max_level, "deepest tree level (0.." + std::to_string(model::kMaxTwoSphereLevel) + ")");
  flags.Add("--display-size", &a->display_size,
            "choose the level for a view this many pixels across (300 -> 5; instead of --max-level)");
  flags.Add("--threshold", &threshold, "refine where the weighted-YUV variance of the 16 children exceeds this (>= 0, inf = never)");
  flags.Add("--rays-per-pair", &rays, "K: stratified rays per evaluated node");
  flags.Add("--codebook", &a->codebook, "VQ codebook size for 4x4 blocks (1..65536; 0 = no VQ)");
  flags.Add("--seed", &seed, "random seed (the model is the same for a seed whatever --threads)");
  flags.Add("--threads", &bo.threads, "worker threads (0 = all cores)");
  flags.Add("--zstd-level", &a->zstd_level, "zstd level of the chunks (1..22)");
  flags.Add("--no-cull", &no_cull, "trace every pair (no bounds test)");
  flags.Add("--quiet", &quiet, "no progress output");
  flags.Add("--json", &a->json, "print one JSON object with the build statistics at the end");
  flags.Add("--shard", &shard_text,
            "I/N: build only shard I of N (0 <= I < N; top-level pairs [3600 I / N, 3600 (I + 1) / N)) and write it "
            "to -o as a part for 'lfbuild merge' (docs/sharding.md)");
  flags.Require("--scene");
  flags.Require("--out");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;

  if (flags.WasSet("--display-size")) {
    if (flags.WasSet("--max-level")) return Usage("give --max-level or --display-size, not both");
    if (a->display_size < 1 || a->display_size > 16384) return Usage("--display-size must be in 1..16384");
    bo.max_level = LevelForDisplaySize(a->display_size);
  } else {
    a->display_size = 0;
  }
  if (bo.max_level < 0 || bo.max_level > model::kMaxTwoSphereLevel)
    return Usage("--max-level " + std::to_string(bo.max_level) + " is above the supported maximum " +
                 std::to_string(model::kMaxTwoSphereLevel) + " (or negative)");
  if (std::isnan(threshold) || threshold < 0) return Usage("--threshold must be >= 0 (or inf)");
  if (rays < 1 || rays > kMaxRaysPerPair) return Usage("--rays-per-pair must be in 1.." + std::to_string(kMaxRaysPerPair));
  if (a->codebook < 0 || a->codebook > 65536) return Usage("--codebook must be in 0..65536");
  if (a->zstd_level < 1 || a->zstd_level > 22) return Usage("--zstd-level must be in 1..22");
  if (bo.threads < 0) return Usage("--threads must be >= 0");
  bo.threshold = threshold;
  bo.rays_per_pair = static_cast<uint32_t>(rays);
  bo.seed = seed;
  bo.cull = !no_cull;
  bo.quiet = quiet;
  if (Status s = CheckWritable(a->out); !s.ok()) return Fail(s);

  a->sharded = flags.WasSet("--shard");
  if (merged && a->sharded) return Usage("the parts' flags hold a --shard");
  if (a->sharded) {
    StatusOr<ShardSpec> sp = ParseShardSpec(shard_text);
    if (!sp.ok()) return Usage(sp.status().message());
    a->shard = *sp;
  }
  return -1;
}

// --shard I/N: traces the shard's trees and writes them as a part.
Status BuildShard(int argc, char** argv, const Args& a, const Tracer& tracer, const std::string& fingerprint,
                  const SceneTransform& xf, uint64_t triangles, std::chrono::steady_clock::time_point t0,
                  std::chrono::steady_clock::time_point t1) {
  BuildPart part;
  BuildPartInfo& pi = part.info;
  pi = NewPartInfo("2sp", argc, argv, a.scene_name, fingerprint, a.shard, model::kTopPairs);
  pi.max_level = a.bo.max_level;
  pi.transform = xf;
  pi.triangles = triangles;
  TwoSphereSceneInfo info;
  LF_ASSIGN_OR_RETURN(part.trees, BuildTwoSphereTrees(tracer, a.bo, pi.first, pi.end, &info));
  pi.background = info.background;
  pi.bound_spheres = info.bound_spheres;
  uint64_t rays = 0, nodes = 0;
  for (const auto& t : part.trees) {
    rays += t.rays;
    for (const auto& l : t.rgb) nodes += l.size();
  }
  nlohmann::json report = {{"first_pair", pi.first}, {"end_pair", pi.end}, {"nodes", nodes}, {"rays_traced", rays}};
  std::string what = "pairs [" + std::to_string(pi.first) + ", " + std::to_string(pi.end) + "), " +
                     std::to_string(nodes) + " nodes";
  return WriteAndReportPart(part, a.out, a.json, std::move(report), what, t0, t1);
}

// The model file's header; records the codebook's index in m->params.
codec::ModelHeader MakeHeader(const Args& a, const SceneTransform& xf, const TwoSphereBuildStats& bs,
                              const model::TwoSphereEncoded& enc, model::TwoSphereModel* m) {
  m->params.set_codebook_size_requested(static_cast<uint32_t>(a.codebook));
  m->params.set_display_size(static_cast<uint32_t>(a.display_size));
  codec::ModelHeader header;
  header.set_kind(lf::model::MODEL_KIND_TWO_SPHERE);
  header.set_name(std::filesystem::path(a.out).stem().string());
  header.set_scene(a.scene_name);
  SetModelTransform(xf, &header);
  header.set_max_level(a.bo.max_level);
  for (uint64_t n : bs.nodes_per_level) header.add_nodes_per_level(n);
  if (enc.has_codebook) {
    m->params.set_block_codebook(header.codebooks_size());
    *header.add_codebooks() = enc.codebook;
  } else {
    m->params.set_block_codebook(-1);
  }
  header.set_params(m->params.SerializeAsString());
  return header;
}

// The build statistics (the --json report without the file's bytes and times).
nlohmann::json BuildStats(const Args& a, const TwoSphereBuildStats& bs, const model::TwoSphereEncoded& enc,
                          uint64_t triangles) {
  const auto& es = enc.stats;
  const TwoSphereBuildOptions& bo = a.bo;
  uint64_t nodes_total = 0;
  for (uint64_t n : bs.nodes_per_level) nodes_total += n;
  return {
      {"kind", "2sp"},
      {"scene", a.scene_name},
      {"out", a.out},
      {"max_level", bo.max_level},
      {"display_size", a.display_size},
      {"threshold", std::isinf(bo.threshold) ? nlohmann::json("inf") : nlohmann::json(bo.threshold)},
      {"rays_per_pair", bo.rays_per_pair},
      {"seed", bo.seed},
      {"threads", ThreadCount(bo.threads)},
      {"triangles", triangles},
      {"nodes_per_level", bs.nodes_per_level},
      {"nodes_total", nodes_total},
      {"nodes_evaluated", bs.nodes_evaluated},
      {"nodes_culled", bs.nodes_culled},
      {"bound_spheres", bs.bound_spheres},
      {"rays_traced", bs.rays_traced},
      {"rays_uniform_equivalent", bs.rays_uniform_equivalent},
      {"rays_fraction_of_uniform",
       bs.rays_uniform_equivalent ? static_cast<double>(bs.rays_traced) / bs.rays_uniform_equivalent : 0.0},
      {"vq_groups", es.vq_groups},
      {"explicit_groups", es.explicit_groups},
      {"codebook", {{"requested", a.codebook}, {"entries", es.codebook_entries}, {"bytes", es.codebook_bytes},
                    {"vq_rmse_8bit", es.vq_rmse}}},
      {"chunks", enc.chunks.size()},
  };
}

}  // namespace

int RunBuild2sp(int argc, char** argv, const MergedParts* merged) {
  Args a;
  if (int rc = ParseArgs(argc, argv, merged != nullptr, &a); rc >= 0) return rc;
  const TwoSphereBuildOptions& bo = a.bo;

  auto t0 = std::chrono::steady_clock::now();
  TwoSphereBuildStats bs;
  SceneTransform xf;
  uint64_t triangles = 0;
  StatusOr<model::TwoSphereModel> built = Status::Internal("not built");
  auto t1 = t0;
  if (merged) {
    const BuildPartInfo& pi = merged->parts[0].info;
    xf = pi.transform;
    triangles = pi.triangles;
    std::vector<TwoSphereTree> trees;
    trees.reserve(model::kTopPairs);
    for (const auto& p : merged->parts)
      for (const auto& t : p.trees) trees.push_back(t);
    TwoSphereSceneInfo info{pi.bound_spheres, pi.background};
    t1 = std::chrono::steady_clock::now();
    built = AssembleTwoSphere(std::move(trees), bo, info, &bs);
  } else {
    StatusOr<Scene> scene = LoadScene(a.scene_name);
    if (!scene.ok()) return Fail(scene.status());
    Scene sc = std::move(scene).value();
    xf = sc.transform;
    const std::string fingerprint = a.sharded ? SceneFingerprint(sc) : std::string();
    StatusOr<std::unique_ptr<Tracer>> tracer = Tracer::Create(std::move(sc));
    if (!tracer.ok()) return Fail(tracer.status());
    triangles = (*tracer)->stats().triangles;
    t1 = std::chrono::steady_clock::now();
    if (a.sharded) {
      Status s = BuildShard(argc, argv, a, **tracer, fingerprint, xf, triangles, t0, t1);
      return s.ok() ? 0 : Fail(s);
    }
    built = BuildTwoSphere(**tracer, bo, &bs);
  }
  if (!built.ok()) return Fail(built.status());
  model::TwoSphereModel m = std::move(built).value();
  auto t2 = std::chrono::steady_clock::now();

  model::TwoSphereEncodeOptions eo;
  eo.codebook_size = static_cast<uint32_t>(a.codebook);
  eo.seed = bo.seed;
  eo.threads = bo.threads;
  eo.zstd_level = a.zstd_level;
  StatusOr<model::TwoSphereEncoded> enc = model::EncodeTwoSphere(m, eo);
  if (!enc.ok()) return Fail(enc.status());
  codec::ModelWriter writer(codec::ModelKind::kTwoSphere);
  for (const auto& c : enc->chunks)
    if (Status s = writer.AddChunk(c.level, c.key(), c.payload, a.zstd_level); !s.ok()) return Fail(s);

  codec::ModelHeader header = MakeHeader(a, xf, bs, *enc, &m);
  nlohmann::json j = BuildStats(a, bs, *enc, triangles);
  // The header's build_json is the statistics without the file size (which
  // depends on the header itself).
  header.set_build_json(j.dump());
  std::string header_bytes = header.SerializeAsString();
  Status fin = writer.Finish(a.out, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(header_bytes.data()),
                                                            header_bytes.size()));
  if (!fin.ok()) return Fail(fin);
  auto t3 = std::chrono::steady_clock::now();
  std::error_code ec;
  uint64_t file_bytes = std::filesystem::file_size(a.out, ec);
  const auto& es = enc->stats;
  j["bytes"] = {{"raw_full", model::RawFullBytes(bo.max_level)},
                {"pure_vq", model::PureVqBytes(bo.max_level, es.codebook_bytes)},
                {"hvq", es.plain_payload_bytes + es.codebook_bytes},
                {"hvq_coded", es.raw_payload_bytes + es.codebook_bytes},
                {"hvq_zstd_chunks", writer.stored_bytes()},
                {"file", file_bytes}};
  j["load_seconds"] = std::chrono::duration<double>(t1 - t0).count();
  j["trace_seconds"] = std::chrono::duration<double>(t2 - t1).count();
  j["encode_seconds"] = std::chrono::duration<double>(t3 - t2).count();
  j["build_seconds"] = std::chrono::duration<double>(t3 - t0).count();
  if (a.json) {
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::fprintf(stderr, "lfbuild 2sp: %s: level %d, %llu nodes, %llu rays (%.1f%% of uniform), %llu bytes -> %s\n",
                 a.scene_name.c_str(), bo.max_level, static_cast<unsigned long long>(j["nodes_total"].get<uint64_t>()),
                 static_cast<unsigned long long>(bs.rays_traced),
                 100.0 * j["rays_fraction_of_uniform"].get<double>(), static_cast<unsigned long long>(file_bytes),
                 a.out.c_str());
  }
  return 0;
}
}  // namespace lf::build
