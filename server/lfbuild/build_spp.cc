// lfbuild spp: builds a sphere-plane (SPP) light-field model.
//
//   lfbuild spp --scene spheres --level 3 --resolution 96 --plane depth -o m.lfm --json
//   lfbuild spp --scene duck.dae --level 3 --resolution 256 --texel-samples 2 -o m.lfm
//   lfbuild spp --scene Wuson.ply --adaptive --level 5 --max-pencils 2000 --tolerance 1e-3 -o m.lfm
#include <chrono>
#include <filesystem>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "common/acquire/build_part.h"
#include "common/acquire/build_spp.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/util/file.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "common/util/log.h"
#include "common/util/parallel.h"
#include "server/lfbuild/commands.h"
#include "server/lfbuild/shard.h"

namespace lf::build {

namespace {

// The values of lfbuild spp's flags.
struct SppFlagValues {
  std::string scene_name, out, plane = "depth", shard_text;
  int level = 3, resolution = 96, layers = 3, threads = 0, zstd_level = 9, quality = 0, max_error = 0;
  int texel_samples = 1;
  int64_t max_pencils = 0;
  double tolerance = 0, target_psnr = 0, depth_max_error = -1;
  bool adaptive = false, json = false, no_warp = false, quiet = false;
};

void AddSppFlags(Flags& flags, SppFlagValues* v) {
  AddSceneFlag(&flags, &v->scene_name);
  flags.Add("-o,--out", &v->out, "output model file (.lfm), written atomically");
  flags.Add("--level", &v->level, "pencil level (uniform), or the depth limit with --adaptive");
  flags.Add("--adaptive", &v->adaptive, "split the pencils with the largest longitudinal error first");
  flags.Add("--max-pencils", &v->max_pencils, "adaptive: leaf pencil budget (0 = 20 * 4^level)");
  flags.Add("--tolerance", &v->tolerance, "adaptive: do not split pencils whose error is at most this (unit-sphere units)");
  flags.Add("--resolution", &v->resolution, "texels along each image's longer axis");
  flags.Add("--texel-samples", &v->texel_samples,
            "anti-aliasing: K x K rays per texel (1..8; 1 = one ray through the texel centre): colour = their mean "
            "(misses = background), stencil = at least half hit, depth = the nearest surface's mean");
  flags.AddChoice("--plane", &v->plane, {"center", "fit", "depth", "multi"},
                  "center: plane through the centre; fit: least-squares plane; depth: + depth map; multi: layers");
  flags.Add("--layers", &v->layers, "--plane multi: number of layers along each direction");
  flags.Add("--zstd-level", &v->zstd_level, "zstd level of the image blobs (1..22)");
  flags.Add("--quality", &v->quality, "0 = lossless images (default); 1..100 = lossy WebP colour at that quality (stencil, depth lossless)");
  flags.Add("--max-error", &v->max_error, "0 = off; 1..32 = near-lossless colour, no sample off by more than this (exclusive with --quality)");
  flags.Add("--target-psnr", &v->target_psnr,
            "0 = off; 20..60 dB = rate target for the rendered result: each image's cheapest colour coding "
            "(skip/lossy residual against the warped decoded parent, AV1 4:4:4, near-lossless) whose covered PSNR reaches "
            "the colour's share of it less the renderer's blending gain (4 dB; 1 dB for images that children are "
            "predicted from); stencil exact, depth bounded");
  flags.Add("--depth-max-error", &v->depth_max_error,
            "depth maps: 0 = lossless 16-bit (default without --target-psnr); 0 < E <= 8 = no covered texel's depth "
            "off by more than E texels along the pencil's direction (stencil stays exact); default with "
            "--target-psnr: chosen per image so the parallax error it causes plus the colour error meet the target");
  flags.Add("--no-warp", &v->no_warp,
            "code every image on its own (no warped-parent residuals, no depth predicted from the parent)");
  AddWorkerThreadsFlag(&flags, &v->threads);
  flags.Add("--json", &v->json, "print one JSON object with the build statistics");
  flags.Add("--quiet", &v->quiet, "no progress bar");
  flags.Add("--shard", &v->shard_text,
            "I/N: build only shard I of N (0 <= I < N; the subtrees under root pencils [20 I / N, 20 (I + 1) / N); "
            "uniform builds only) and write it to -o as a part for 'lfbuild merge' (docs/sharding.md)");
  flags.Require("--scene");
  flags.Require("--out");
}

// The build options of the parsed flags, checked.
StatusOr<SppBuildOptions> SppOptionsOf(const Flags& flags, const SppFlagValues& v) {
  if (flags.WasSet("--depth-max-error") && !(v.depth_max_error >= 0))
    return Status::InvalidArgument("--depth-max-error must be in 0..8 texels (0 = lossless)");
  if (v.max_pencils < 0) return Status::InvalidArgument("--max-pencils must be >= 0");
  if (!v.adaptive && (flags.WasSet("--max-pencils") || flags.WasSet("--tolerance")))
    return Status::InvalidArgument("--max-pencils and --tolerance need --adaptive");
  if (v.plane != "multi" && flags.WasSet("--layers")) return Status::InvalidArgument("--layers needs --plane multi");
  SppBuildOptions o;
  o.level = v.level;
  o.adaptive = v.adaptive;
  o.max_pencils = static_cast<uint64_t>(v.max_pencils);
  o.tolerance = v.tolerance;
  o.resolution = v.resolution;
  o.texel_samples = v.texel_samples;
  o.plane = *model::ParseSppPlane(v.plane);
  o.layers = v.layers;
  o.warp = !v.no_warp;
  o.zstd_level = v.zstd_level;
  o.quality = v.quality;
  o.max_error = v.max_error;
  o.target_psnr = v.target_psnr;
  o.depth_max_error = flags.WasSet("--depth-max-error") ? v.depth_max_error : -1;
  o.threads = v.threads;
  o.progress = !v.quiet;
  o.scene = v.scene_name;
  o.name = v.scene_name.substr(v.scene_name.find_last_of('/') + 1);
  LF_RETURN_IF_ERROR(ValidateSppOptions(o));
  return o;
}

// Builds shard `shard` of the scene and writes it to `out` as a part.
Status BuildAndWritePart(const Tracer& tracer, const SppBuildOptions& o, const SppFlagValues& v, int argc,
                         char** argv, const std::string& fingerprint, const SceneTransform& xf, const ShardSpec& shard,
                         std::chrono::steady_clock::time_point t0, std::chrono::steady_clock::time_point t1) {
  BuildPart part;
  BuildPartInfo& pi = part.info;
  pi = NewPartInfo("spp", argc, argv, v.scene_name, fingerprint, shard, kSppRootFaces);
  pi.max_level = v.level;
  pi.transform = xf;
  pi.background = tracer.background();
  pi.triangles = tracer.stats().triangles;
  LF_ASSIGN_OR_RETURN(part.owners, BuildSppShard(tracer, o, static_cast<int>(pi.first), static_cast<int>(pi.end)));
  nlohmann::json report = {{"first_face", pi.first}, {"end_face", pi.end}, {"images", part.owners.size()}};
  std::string what = "root pencils [" + std::to_string(pi.first) + ", " + std::to_string(pi.end) + "), " +
                     std::to_string(part.owners.size()) + " images";
  return WriteAndReportPart(part, v.out, v.json, std::move(report), what, t0, t1);
}

// Writes the built model and prints its report (JSON or one line).
Status WriteAndReport(const SppBuildResult& r, const SppFlagValues& v, std::chrono::steady_clock::time_point t0,
                      std::chrono::steady_clock::time_point t1) {
  auto t2 = std::chrono::steady_clock::now();
  LF_RETURN_IF_ERROR(WriteFileAtomic(v.out, r.file));
  nlohmann::json rep = r.report;
  rep["out"] = v.out;
  rep["threads"] = ThreadCount(v.threads);
  rep["load_seconds"] = std::chrono::duration<double>(t1 - t0).count();
  rep["build_seconds"] = std::chrono::duration<double>(t2 - t1).count();
  if (v.json) {
    std::printf("%s\n", rep.dump().c_str());
  } else {
    std::fprintf(stderr, "lfbuild spp: %s: %llu images, %llu leaf pencils, %llu bytes (%.1f:1) in %.2f s -> %s\n",
                 v.scene_name.c_str(), static_cast<unsigned long long>(rep["images"].get<uint64_t>()),
                 static_cast<unsigned long long>(rep["leaf_pencils"].get<uint64_t>()),
                 static_cast<unsigned long long>(r.file.size()), rep["compression_ratio"].get<double>(),
                 rep["build_seconds"].get<double>(), v.out.c_str());
  }
  return Status::Ok();
}

}  // namespace

int RunBuildSpp(int argc, char** argv, const MergedParts* merged) {
  Flags flags("lfbuild spp",
              "Builds a sphere-plane (SPP) light field: pencils of the geodesic icosahedron\n"
              "(20 at level 0, x4 per level), one orthographic Embree render per pencil on\n"
              "its plane, uniform or adaptive, coded one chunk per pencil (row prediction +\n"
              "zstd, stencil lossless, children against their warped parent).");
  SppFlagValues v;
  AddSppFlags(flags, &v);
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;

  auto fail = [](const Status& s) {
    std::fprintf(stderr, "lfbuild spp: %s\n", s.ToString().c_str());
    return 1;
  };
  StatusOr<SppBuildOptions> opts = SppOptionsOf(flags, v);
  if (!opts.ok()) return fail(opts.status());
  const SppBuildOptions& o = *opts;

  if (merged && flags.WasSet("--shard")) return fail(Status::InvalidArgument("the parts' flags hold a --shard"));
  ShardSpec shard;
  if (flags.WasSet("--shard")) {
    if (v.adaptive)
      return fail(Status::InvalidArgument(
          "--shard needs a uniform build: --adaptive chooses its splits over all pencils at once"));
    StatusOr<ShardSpec> sp = ParseShardSpec(v.shard_text);
    if (!sp.ok()) return fail(sp.status());
    shard = *sp;
  }

  auto t0 = std::chrono::steady_clock::now();
  auto t1 = t0;
  StatusOr<SppBuildResult> r = Status::Internal("not built");
  if (merged) {
    const BuildPartInfo& pi = merged->parts[0].info;
    std::vector<SppOwnerRecord> records;
    for (const auto& p : merged->parts)
      for (const auto& ow : p.owners) records.push_back(ow);
    r = MergeSppShards(o, SppSceneInfo{pi.transform, pi.background}, std::move(records));
  } else {
    StatusOr<Scene> scene = LoadScene(v.scene_name);
    if (!scene.ok()) return fail(scene.status());
    const std::string fingerprint = flags.WasSet("--shard") ? SceneFingerprint(*scene) : std::string();
    const SceneTransform xf = scene->transform;
    StatusOr<std::unique_ptr<Tracer>> tracer = Tracer::Create(std::move(scene).value());
    if (!tracer.ok()) return fail(tracer.status());
    t1 = std::chrono::steady_clock::now();
    if (flags.WasSet("--shard")) {
      Status s = BuildAndWritePart(**tracer, o, v, argc, argv, fingerprint, xf, shard, t0, t1);
      return s.ok() ? 0 : fail(s);
    }
    r = BuildSpp(**tracer, o);
  }
  if (!r.ok()) return fail(r.status());
  if (Status s = WriteAndReport(*r, v, t0, t1); !s.ok()) return fail(s);
  return 0;
}

}  // namespace lf::build
