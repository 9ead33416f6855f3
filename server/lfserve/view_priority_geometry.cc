// MakeViewPriority: binds the view priority to the sphere geometry of each kind.
#include "server/lfserve/view_priority.h"

namespace lf::serve {

std::unique_ptr<ViewPriority> MakeViewPriority(const codec::ModelReader& reader) {
  (void)reader;
  return nullptr;  // TODO(serve): wire lf_geometry centre directions once common/geometry has them
}

}  // namespace lf::serve
