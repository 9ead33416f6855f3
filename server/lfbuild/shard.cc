// lfbuild merge, and the shard helpers of lfbuild 2sp/spp (shard.h).
#include "server/lfbuild/shard.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "common/util/file.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "server/lfbuild/commands.h"

namespace lf::build {

StatusOr<ShardSpec> ParseShardSpec(const std::string& text) {
  auto bad = [&](const std::string& why) {
    return Status::InvalidArgument("--shard '" + text + "': " + why + " (want I/N, 0 <= I < N, e.g. 0/4)");
  };
  size_t slash = text.find('/');
  if (slash == std::string::npos || slash == 0 || slash + 1 == text.size()) return bad("not I/N");
  auto num = [](const std::string& s, uint64_t* v) {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos) return false;
    *v = std::strtoull(s.c_str(), nullptr, 10);
    return true;
  };
  uint64_t i = 0, n = 0;
  if (!num(text.substr(0, slash), &i) || !num(text.substr(slash + 1), &n)) return bad("not two decimal numbers");
  if (n < 1 || n > kMaxBuildShards) return bad("N must be in 1.." + std::to_string(kMaxBuildShards));
  if (i >= n) return bad("I must be below N");
  return ShardSpec{static_cast<uint32_t>(i), static_cast<uint32_t>(n)};
}

std::vector<std::string> CanonicalBuildArgs(int argc, char** argv) {
  std::vector<std::string> out;
  for (int k = 1; k < argc; ++k) {
    std::string a = argv[k];
    if (a == "--quiet" || a == "--json") continue;
    bool dropped = false;
    for (const char* f : {"--shard", "-o", "--out", "--threads"}) {
      std::string fs = f;
      if (a == fs) {
        ++k;  // and its value
        dropped = true;
        break;
      }
      if (a.rfind(fs + "=", 0) == 0) {
        dropped = true;
        break;
      }
    }
    if (!dropped) out.push_back(a);
  }
  return out;
}

Status WriteBuildPart(const BuildPart& part, const std::string& out) {
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, EncodeBuildPart(part));
  return WriteFileAtomic(out, bytes);
}

BuildPartInfo NewPartInfo(const char* command, int argc, char** argv, const std::string& scene,
                          const std::string& fingerprint, ShardSpec shard, uint32_t roots) {
  BuildPartInfo pi;
  pi.command = command;
  pi.args = CanonicalBuildArgs(argc, argv);
  pi.scene = scene;
  pi.scene_fingerprint = fingerprint;
  pi.shard = shard.index;
  pi.shards = shard.count;
  std::tie(pi.first, pi.end) = ShardRange(shard.index, shard.count, roots);
  return pi;
}

Status WriteAndReportPart(const BuildPart& part, const std::string& out, bool json, nlohmann::json report,
                          const std::string& what, std::chrono::steady_clock::time_point t0,
                          std::chrono::steady_clock::time_point t1) {
  LF_RETURN_IF_ERROR(WriteBuildPart(part, out));
  const BuildPartInfo& pi = part.info;
  std::error_code ec;
  const uint64_t bytes = std::filesystem::file_size(out, ec);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (json) {
    report["kind"] = pi.command;
    report["part"] = out;
    report["shard"] = pi.shard;
    report["shards"] = pi.shards;
    report["scene_fingerprint"] = pi.scene_fingerprint;
    report["bytes"] = bytes;
    report["load_seconds"] = std::chrono::duration<double>(t1 - t0).count();
    report["build_seconds"] = secs;
    std::printf("%s\n", report.dump().c_str());
  } else {
    std::fprintf(stderr, "lfbuild %s: %s: shard %u/%u, %s, %llu bytes in %.2f s -> %s\n", pi.command.c_str(),
                 pi.scene.c_str(), pi.shard, pi.shards, what.c_str(), static_cast<unsigned long long>(bytes), secs,
                 out.c_str());
  }
  return Status::Ok();
}

int RunMerge(int argc, char** argv) {
  Flags flags("lfbuild merge",
              "Merges the parts of a sharded build (lfbuild 2sp|spp FLAGS --shard I/N -o PART, one\n"
              "per I in 0..N-1) into the model file that 'lfbuild 2sp|spp FLAGS -o OUT' writes:\n"
              "byte for byte the same for the same flags and seed (2SP: with the same -o path and\n"
              "--threads, which the file's statistics record; the VQ codebook is trained and the\n"
              "model coded here). Refuses parts of different flags, scenes or shard counts, and missing or\n"
              "repeated shards, naming them; writes nothing then.\n\n"
              "  lfbuild merge part-*.lfp -o model.lfm");
  std::vector<std::string> inputs;
  std::string out;
  int threads = 0;
  bool json = false, quiet = false;
  flags.AllowPositional("PART", &inputs);
  flags.Add("-o,--out", &out, "output model file (.lfm), written atomically");
  AddWorkerThreadsFlag(&flags, &threads, "the merge's coding");
  flags.Add("--json", &json, "print the build statistics as the one-process build does");
  flags.Add("--quiet", &quiet, "no progress output");
  flags.Require("--out");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  auto fail = [](const Status& s) {
    std::fprintf(stderr, "lfbuild merge: %s\n", s.ToString().c_str());
    return 1;
  };
  if (inputs.empty()) {
    std::fprintf(stderr, "lfbuild merge: no parts given (lfbuild merge PART... -o OUT)\n");
    return 2;
  }
  if (threads < 0) {
    std::fprintf(stderr, "lfbuild merge: --threads must be >= 0\n");
    return 2;
  }
  MergedParts merged;
  for (const auto& in : inputs) {
    StatusOr<std::vector<uint8_t>> bytes = ReadFileBytes(in);
    if (!bytes.ok()) return fail(bytes.status());
    StatusOr<BuildPart> p = DecodeBuildPart(std::move(bytes).value(), in);
    if (!p.ok()) return fail(p.status());
    merged.parts.push_back(std::move(p).value());
  }
  if (Status s = CheckPartsBelongTogether(merged.parts, inputs); !s.ok()) return fail(s);
  std::sort(merged.parts.begin(), merged.parts.end(),
            [](const BuildPart& a, const BuildPart& b) { return a.info.shard < b.info.shard; });
  const BuildPartInfo& info = merged.parts[0].info;
  std::vector<std::string> args = {info.command};
  args.insert(args.end(), info.args.begin(), info.args.end());
  args.insert(args.end(), {"-o", out, "--threads", std::to_string(threads)});
  if (quiet) args.push_back("--quiet");
  if (json) args.push_back("--json");
  std::vector<char*> av;
  for (auto& a : args) av.push_back(a.data());
  av.push_back(nullptr);
  const int ac = static_cast<int>(args.size());
  return info.command == "2sp" ? RunBuild2sp(ac, av.data(), &merged) : RunBuildSpp(ac, av.data(), &merged);
}

}  // namespace lf::build
