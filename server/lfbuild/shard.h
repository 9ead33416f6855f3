// Sharded builds in lfbuild: `2sp|spp ... --shard I/N -o PART` and
// `merge PART... -o OUT` (common/acquire/build_part.h, docs/sharding.md).
#pragma once

#include <string>
#include <vector>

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

}  // namespace lf::build
