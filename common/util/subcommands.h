// Tools made of subcommands (lfbuild 2sp|spp|merge, lftool COMMAND, lftool
// sphere stats|locate|raster, lftool model info|verify|recode): one dispatcher
// for "PROGRAM NAME [args]", with the same --help, --version, unknown-name and
// exception handling everywhere.
//
//   const lf::Subcommand kCommands[] = {{"stats", RunStats}, {"locate", RunLocate}};
//   return lf::RunSubcommand({"lftool sphere", "subcommand", Usage}, kCommands, argc, argv);
#pragma once

#include <cstdio>
#include <span>

namespace lf {

struct Subcommand {
  const char* name;
  int (*run)(int argc, char** argv);  // called with argv[0] = the subcommand's name
  const char* help = "";              // one line, for a usage text made from the table
};

struct SubcommandSet {
  const char* program;      // "lftool sphere": the prefix of every message
  const char* kind;         // "command" or "subcommand": "unknown <kind> 'x'"
  void (*usage)(FILE* out);
  bool version = false;     // --version prints VersionLine(program)
};

// argv[1] names the subcommand: none prints the usage to stderr (exit 2);
// --help, -h or help prints it to stdout (0); --version (when the set has one)
// prints the version line (0); a subcommand runs with argv + 1, an exception it
// throws is "PROGRAM NAME: error: what" (1); an unknown name is
// "PROGRAM: unknown KIND 'x'" and the usage on stderr (2).
int RunSubcommand(const SubcommandSet& set, std::span<const Subcommand> commands, int argc, char** argv);

// The table's rows as "  NAME  HELP" lines, NAME padded to `width`.
void PrintSubcommands(FILE* out, std::span<const Subcommand> commands, int width);

}  // namespace lf
