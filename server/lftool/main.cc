// lftool: inspects sphere subdivisions and model files, renders, compares
// images and measures the speed/accuracy trade.
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "common/util/subcommands.h"
#include "server/lftool/commands.h"

namespace lf::tool {

// `lftool truth SCENE [camera flags]` is `lftool render --scene SCENE [camera flags]`.
int RunTruth(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    std::fputs(
        "Usage: lftool truth SCENE [--eye X,Y,Z --look X,Y,Z --fov DEG --width W --height H --out FILE]\n\n"
        "Ray-traces the ground truth of SCENE (a mesh path or a built-in name, see\n"
        "'lfbuild --list-scenes'); the same as 'lftool render --scene SCENE'. Run\n"
        "'lftool render --help' for every camera and output flag.\n",
        argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  std::vector<char*> args;
  static char render[] = "render", scene_flag[] = "--scene";
  args.push_back(render);
  args.push_back(scene_flag);
  for (int i = 1; i < argc; ++i) args.push_back(argv[i]);
  args.push_back(nullptr);
  return RunRender(static_cast<int>(args.size()) - 1, args.data());
}

}  // namespace lf::tool

namespace {

const lf::Subcommand kCommands[] = {
    {"sphere", lf::tool::RunSphere, "sphere subdivisions: stats, locate, raster"},
    {"model", lf::tool::RunModel, "model files: info, verify"},
    {"render", lf::tool::RunRender, "render a model (2SP or SPP) or the ground truth to EXR/PNG"},
    {"truth", lf::tool::RunTruth, "ray-trace the ground truth of a scene (render --scene)"},
    {"compare", lf::tool::RunCompare, "PSNR and SSIM between two images"},
    {"eval", lf::tool::RunEval, "sweep parameters and measure bytes, time and accuracy"},
    {"eval-session", lf::tool::RunEvalSession, "quality over time of a streamed session over a shaped link"},
};

void Usage(FILE* out) {
  std::fputs(
      "Usage: lftool COMMAND [args]\n\n"
      "Inspects sphere subdivisions and light-field models, renders and measures.\n\n"
      "Commands:\n",
      out);
  lf::PrintSubcommands(out, kCommands, 13);
  std::fputs("  --version     print the version\n\nRun 'lftool COMMAND --help' for a command's flags.\n", out);
}

}  // namespace

int main(int argc, char** argv) {
  return lf::RunSubcommand({"lftool", "command", Usage, /*version=*/true}, kCommands, argc, argv);
}
