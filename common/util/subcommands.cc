#include "common/util/subcommands.h"

#include <exception>
#include <string>

#include "common/util/version.h"

namespace lf {

int RunSubcommand(const SubcommandSet& set, std::span<const Subcommand> commands, int argc, char** argv) {
  if (argc < 2) {
    set.usage(stderr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    set.usage(stdout);
    return 0;
  }
  if (set.version && name == "--version") {
    std::printf("%s\n", VersionLine(set.program).c_str());
    return 0;
  }
  for (const Subcommand& c : commands) {
    if (name != c.name) continue;
    try {
      return c.run(argc - 1, argv + 1);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s %s: error: %s\n", set.program, c.name, e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "%s: unknown %s '%s'\n\n", set.program, set.kind, name.c_str());
  set.usage(stderr);
  return 2;
}

void PrintSubcommands(FILE* out, std::span<const Subcommand> commands, int width) {
  for (const Subcommand& c : commands) std::fprintf(out, "  %-*s %s\n", width, c.name, c.help);
}

}  // namespace lf
