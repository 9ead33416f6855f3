// lfbuild: makes 2SP and SPP light-field models from meshes and built-in scenes.
#include <cstdio>
#include <exception>
#include <string>

#include "common/util/version.h"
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
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    Usage(stderr);
    return 2;
  }
  std::string cmd = argv[1];
  try {
    if (cmd == "--help" || cmd == "-h") {
      Usage(stdout);
      return 0;
    }
    if (cmd == "--version") {
      std::printf("%s\n", lf::VersionLine("lfbuild").c_str());
      return 0;
    }
    if (cmd == "--list-scenes" || cmd == "list-scenes") return lf::build::RunListScenes(argc - 1, argv + 1);
    if (cmd == "2sp") return lf::build::RunBuild2sp(argc - 1, argv + 1);
    if (cmd == "spp") return lf::build::RunBuildSpp(argc - 1, argv + 1);
    if (cmd == "merge") return lf::build::RunMerge(argc - 1, argv + 1);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lfbuild %s: error: %s\n", cmd.c_str(), e.what());
    return 1;
  }
  std::fprintf(stderr, "lfbuild: unknown command '%s'\n\n", cmd.c_str());
  Usage(stderr);
  return 2;
}
