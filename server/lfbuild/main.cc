// lfbuild: makes 2SP and SPP light-field models from meshes and built-in scenes.
#include <cstdio>
#include <string>

#include "common/util/subcommands.h"
#include "server/lfbuild/commands.h"

namespace {
void Usage(FILE* out) {
  std::fputs(
      "Usage: lfbuild 2sp|spp --scene SCENE -o FILE.lfm [flags]\n"
      "       lfbuild 2sp|spp --scene SCENE [flags] --shard I/N -o PART.lfp\n"
      "       lfbuild merge PART.lfp... -o FILE.lfm\n"
      "       lfbuild --list-scenes\n\n"
      "Builds a uniformly sampled light field of a mesh (OBJ, PLY, glTF, COLLADA, ...)\n"
      "or a built-in scene, and writes it as a compressed model file.\n\n"
      "Commands:\n"
      "  2sp            two-sphere parameterization (hierarchical trees of patch pairs)\n"
      "  spp            sphere-plane parameterization (pencil hierarchy of parallel projections)\n"
      "  merge          merges the parts of a sharded build (--shard I/N) into the model file,\n"
      "                 byte for byte the one-process build's (docs/sharding.md)\n"
      "  --list-scenes  the built-in scenes\n"
      "  --version      print the version\n\n"
      "Run 'lfbuild 2sp --help', 'lfbuild spp --help' or 'lfbuild merge --help' for flags.\n",
      out);
}

const lf::Subcommand kCommands[] = {
    {"2sp", [](int argc, char** argv) { return lf::build::RunBuild2sp(argc, argv); }},
    {"spp", [](int argc, char** argv) { return lf::build::RunBuildSpp(argc, argv); }},
    {"merge", lf::build::RunMerge},
    {"--list-scenes", lf::build::RunListScenes},
    {"list-scenes", lf::build::RunListScenes},
};
}  // namespace

int main(int argc, char** argv) {
  return lf::RunSubcommand({"lfbuild", "command", Usage, /*version=*/true}, kCommands, argc, argv);
}
