// lfbuild's subcommands, one file each (build_2sp.cc, build_spp.cc, scenes in
// list_scenes.cc); main.cc only dispatches. argv[0] is the subcommand's name.
#pragma once

namespace lf::build {

struct MergedParts;  // shard.h
// With `merged`: the merge of a sharded build (argv is the parts' flags plus
// the merge's -o and --threads); the model comes from the parts, not the scene.
int RunBuild2sp(int argc, char** argv, const MergedParts* merged = nullptr);
int RunBuildSpp(int argc, char** argv, const MergedParts* merged = nullptr);
int RunMerge(int argc, char** argv);
int RunListScenes(int argc, char** argv);

}  // namespace lf::build
