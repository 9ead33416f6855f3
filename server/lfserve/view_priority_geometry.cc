// MakeViewPriority: binds the view priority to the sphere geometry of each
// kind (common/geometry/sphere.h): SPP pencil centres and radii from the
// pencil ids, the 60 top-level 2SP patch centres.
#include <algorithm>
#include <cmath>

#include "common/geometry/sphere.h"
#include "server/lfserve/view_priority.h"

namespace lf::serve {

std::unique_ptr<ViewPriority> MakeViewPriority(const codec::ModelReader& reader) {
  namespace g = lf::geometry;
  const auto& chunks = reader.chunks();
  if (reader.kind() == codec::ModelKind::kSpherePlane) {
    std::vector<glm::dvec3> dirs(chunks.size(), glm::dvec3(0, 0, 1));
    std::vector<double> radii(chunks.size(), -10.0);  // negative: never "in view" (unknown key)
    for (size_t i = 0; i < chunks.size(); ++i) {
      g::PatchId id(chunks[i].key);
      if (!id.IsValid(g::TopFaces(g::Generator::kSPP))) continue;
      g::Corners c = g::PatchCorners(g::Generator::kSPP, id);
      dirs[i] = g::Centre(c);
      radii[i] = g::AngularRadius(c);
    }
    return MakeSppPriority(std::move(dirs), std::move(radii));
  }
  std::vector<glm::dvec3> centres(g::TopFaces(g::Generator::k2SP));
  double radius = 0;
  for (int f = 0; f < static_cast<int>(centres.size()); ++f) {
    const g::Corners& c = g::TopCorners(g::Generator::k2SP, f);
    centres[f] = g::Centre(c);
    radius = std::max(radius, g::AngularRadius(c));
  }
  std::vector<uint64_t> keys(chunks.size());
  for (size_t i = 0; i < chunks.size(); ++i) keys[i] = chunks[i].key;
  return MakeTwoSpherePriority(std::move(centres), 2 * std::sin(radius / 2), std::move(keys));
}

}  // namespace lf::serve
