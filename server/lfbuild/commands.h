// lfbuild's subcommands, one file each (build_2sp.cc, build_spp.cc, scenes in
// list_scenes.cc); main.cc only dispatches. argv[0] is the subcommand's name.
#pragma once

namespace lf::build {

int RunBuild2sp(int argc, char** argv);
int RunBuildSpp(int argc, char** argv);
int RunListScenes(int argc, char** argv);

}  // namespace lf::build
