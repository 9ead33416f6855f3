// The product's version, as every tool's --version prints it (one place: the
// CMake project version, passed to version.cc at build time).
#pragma once

#include <string>
#include <string_view>

namespace lf {

// "0.1.0": the `project(lightfield VERSION ...)` of the top-level CMakeLists.txt.
std::string_view Version();
// "lfbuild (lightfield) 0.1.0": the --version line of `tool`.
std::string VersionLine(std::string_view tool);

}  // namespace lf
