// Sharded builds in lfbuild: `2sp|spp ... --shard I/N -o PART` and
// `merge PART... -o OUT` (common/acquire/build_part.h, docs/sharding.md).
#pragma once

#include <chrono>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/acquire/build_part.h"
#include "common/util/status.h"

namespace lf::build {

struct ShardSpec {
  uint32_t index = 0, count = 1;
};
// "I/N" with 0 <= I < N <= kMaxBuildShards; InvalidArgument naming the problem.
StatusOr<ShardSpec> ParseShardSpec(const std::string& text);

// The build's flags as a part records them: argv[1..argc) without the ones
// that do not change the model's contents (--shard, -o/--out, --threads,
// --quiet, --json). Merge re-parses these with its own -o and --threads.
std::vector<std::string> CanonicalBuildArgs(int argc, char** argv);

// What `lfbuild merge` hands the builder: every part, checked to belong
// together, in shard order.
struct MergedParts {
  std::vector<BuildPart> parts;
};

// Writes `part` to `out` atomically (the part's info must be filled in).
Status WriteBuildPart(const BuildPart& part, const std::string& out);

// What every part records of its build: `command` ("2sp" or "spp"), the flags
// (CanonicalBuildArgs), the scene and its fingerprint, and shard `shard`'s range
// of the command's `roots` roots (ShardRange). The caller adds the rest.
BuildPartInfo NewPartInfo(const char* command, int argc, char** argv, const std::string& scene,
                          const std::string& fingerprint, ShardSpec shard, uint32_t roots);

// Writes `part` to `out` (WriteBuildPart) and reports it: with `json`, one line
// of `report` plus "kind", "part", "shard", "shards", "scene_fingerprint",
// "bytes", "load_seconds" (t0 to t1) and "build_seconds" (t0 to now) on stdout;
// otherwise "lfbuild KIND: SCENE: shard I/N, WHAT, B bytes in S s -> OUT" on
// stderr.
Status WriteAndReportPart(const BuildPart& part, const std::string& out, bool json, nlohmann::json report,
                          const std::string& what, std::chrono::steady_clock::time_point t0,
                          std::chrono::steady_clock::time_point t1);

}  // namespace lf::build
