// Every tool answers --version with one line naming itself and the product's
// version, exit 0 (packages, bug reports and the fleet's logs rely on it).
#include <gtest/gtest.h>

#include <string>

#include "common/util/version.h"
#include "tests/tools/tool_process.h"

namespace {

TEST(ToolsVersion, EveryToolPrintsItsNameAndTheVersion) {
  const std::string dir = lf::testing::TempDir("tools_version");
  const std::pair<const char*, const char*> tools[] = {
      {"lfbuild", LFBUILD_BIN}, {"lftool", LFTOOL_BIN}, {"lfserve", LFSERVE_BIN},
      {"lfview", LFVIEW_BIN},   {"lfload", LFLOAD_BIN},
  };
  for (const auto& [name, bin] : tools) {
    SCOPED_TRACE(name);
    const auto v = lf::testing::RunProgram({bin, "--version"}, dir);
    EXPECT_EQ(v.exit_code, 0) << v.err;
    EXPECT_EQ(v.out, lf::VersionLine(name) + "\n");
    const auto help = lf::testing::RunProgram({bin, "--help"}, dir);
    EXPECT_EQ(help.exit_code, 0) << help.err;
    EXPECT_NE(help.out.find("--version"), std::string::npos) << help.out;
  }
}

}  // namespace
