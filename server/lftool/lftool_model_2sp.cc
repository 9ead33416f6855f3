// `lftool model info`'s description of a 2SP model's params
// (lf.model.TwoSphereParams, common/model/two_sphere.proto), and
// `lftool model recode` (a 2SP model's chunks in another chunk coding).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/model/two_sphere.h"
#include "common/util/file.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "server/lftool/commands.h"
#include "server/lftool/model_describe.h"

namespace lf::tool {

nlohmann::json DescribeTwoSphereParams(const std::string& params_bytes) {
  auto p = model::ParseTwoSphereParams(params_bytes);
  if (!p.ok()) return {{"error", p.status().ToString()}};
  return {{"format_version", p->format_version()},
          {"max_level", p->max_level()},
          {"rays_per_pair", p->rays_per_pair()},
          {"threshold", std::isinf(p->threshold()) ? nlohmann::json("inf") : nlohmann::json(p->threshold())},
          {"seed", p->seed()},
          {"background_rgb", p->background_rgb()},
          {"yuv_weights", {p->weight_y(), p->weight_u(), p->weight_v()}},
          {"block_codebook", p->block_codebook()},
          {"codebook_size_requested", p->codebook_size_requested()},
          {"display_size", p->display_size()},
          {"rays_traced", p->rays_traced()},
          {"rays_uniform_equivalent", p->rays_uniform_equivalent()},
          {"nodes_culled", p->nodes_culled()},
          {"bound_spheres", p->bound_spheres()}};
}

}  // namespace lf::tool

namespace lf::tool {

int RunModelRecode2sp(int argc, char** argv) {
  Flags f("lftool model recode",
          "Re-codes the chunks of a 2SP model file into chunk coding 1 (plain bytes), 2\n"
          "(rANS streams) or 3 (streams, context-coded where smaller) and writes the result atomically; the decoded model (every node\n"
          "colour and refine flag) is the same (common/model/TWO_SPHERE_FORMAT.md).");
  std::vector<std::string> files;
  std::string out;
  int coding = static_cast<int>(model::kTwoSphereCodingSmaller), zstd_level = 19, threads = 0;
  bool json = false;
  f.Add("-o,--out", &out, "output model file (.lfm)");
  f.Add("--coding", &coding, "chunk coding: 1 (plain), 2 (streams), 3 (context-coded streams) or 0 (per chunk coding 3 or 1, the smaller after zstd, as lfbuild)");
  f.Add("--zstd-level", &zstd_level, "zstd level of the chunks (1..22; a chunk is stored raw when zstd is not smaller)");
  AddWorkerThreadsFlag(&f, &threads, "the coding (the bytes do not depend on it)");
  f.Add("--json", &json, "print one JSON object with the sizes");
  f.AllowPositional("IN.lfm", &files);
  f.RequirePositional(1, "one IN.lfm");
  f.Require("--out");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  if (coding < 0 || coding > 3) {
    std::fprintf(stderr, "lftool model recode: --coding must be 0, 1, 2 or 3\n");
    return 2;
  }
  if (zstd_level < 1 || zstd_level > 22) {
    std::fprintf(stderr, "lftool model recode: --zstd-level must be in 1..22\n");
    return 2;
  }
  auto fail = [](const Status& s) {
    std::fprintf(stderr, "lftool model recode: %s\n", s.ToString().c_str());
    return 1;
  };
  auto t0 = std::chrono::steady_clock::now();
  auto r = codec::ModelReader::Open(files[0]);
  if (!r.ok()) return fail(r.status());
  auto bytes = model::RecodeTwoSphereFile(*r, static_cast<uint32_t>(coding), zstd_level, threads);
  if (!bytes.ok()) return fail(bytes.status());
  if (Status s = WriteFileAtomic(out, *bytes); !s.ok()) return fail(s);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const uint64_t in_bytes = r->file_bytes().size();
  if (json) {
    nlohmann::json j = {{"in", files[0]}, {"out", out}, {"coding", coding}, {"in_bytes", in_bytes},
                        {"out_bytes", bytes->size()}, {"seconds", secs}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::fprintf(stderr, "lftool model recode: %s (%llu bytes) -> %s (%llu bytes, coding %d)\n", files[0].c_str(),
                 static_cast<unsigned long long>(in_bytes), out.c_str(), static_cast<unsigned long long>(bytes->size()),
                 coding);
  }
  return 0;
}

}  // namespace lf::tool
