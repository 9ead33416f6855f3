#include "common/util/version.h"

#ifndef LF_VERSION
#error "LF_VERSION is defined by common/util/CMakeLists.txt"
#endif

namespace lf {

std::string_view Version() { return LF_VERSION; }

std::string VersionLine(std::string_view tool) {
  return std::string(tool) + " (lightfield) " + std::string(Version());
}

}  // namespace lf
