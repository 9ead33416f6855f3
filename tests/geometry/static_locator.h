// The Locator of each generator for queries up to kLevel, built once per
// process on first use (the geometry tests and benchmarks share it).
#pragma once

#include "common/geometry/locator.h"

namespace lf::geometry {

template <int kLevel>
const Locator& StaticLocator(Generator g) {
  static const Locator k2sp(Generator::k2SP, kLevel);
  static const Locator kspp(Generator::kSPP, kLevel);
  return g == Generator::k2SP ? k2sp : kspp;
}

}  // namespace lf::geometry
