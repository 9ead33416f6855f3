// lfbuild --list-scenes: the built-in scene names with one-line descriptions.
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "common/acquire/scene.h"
#include "common/util/flags.h"
#include "server/lfbuild/commands.h"

namespace lf::build {

int RunListScenes(int argc, char** argv) {
  Flags flags("lfbuild --list-scenes",
              "The built-in scenes (usable wherever a SCENE is asked for; a mesh file path\n"
              "works there too: OBJ, PLY, glTF, COLLADA and the other formats assimp reads).");
  bool json = false;
  flags.Add("--json", &json, "print a JSON array of {name, description}");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  if (json) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& s : BuiltinScenes()) j.push_back({{"name", s.name}, {"description", s.description}});
    std::printf("%s\n", j.dump().c_str());
    return 0;
  }
  for (const auto& s : BuiltinScenes()) std::printf("%-10s %s\n", s.name, s.description);
  return 0;
}

}  // namespace lf::build
