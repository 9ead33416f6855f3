#include "client/lfview/model_background.h"

#include "common/model/spp.pb.h"
#include "common/model/two_sphere.h"
#include "common/model/two_sphere.pb.h"
#include "common/render/image.h"

namespace lf::view {

StatusOr<glm::vec3> ModelBackgroundLinear(const codec::ModelHeader& header) {
  if (header.kind() == model::MODEL_KIND_SPHERE_PLANE) {
    model::SppParams p;
    if (!p.ParseFromString(header.params())) return Status::Corruption("model header: SPP parameters do not parse");
    return glm::vec3(p.background_r(), p.background_g(), p.background_b());
  }
  if (header.kind() == model::MODEL_KIND_TWO_SPHERE) {
    model::TwoSphereParams p;
    if (!p.ParseFromString(header.params())) return Status::Corruption("model header: 2SP parameters do not parse");
    // 8-bit sRGB codes, as the 2SP renderers decode them.
    auto ch = [&](int c) { return SrgbToLinear(model::RgbChannel(p.background_rgb(), c) / 255.0f); };
    return glm::vec3(ch(0), ch(1), ch(2));
  }
  return Status::Corruption("model header: unknown kind " + std::to_string(header.kind()));
}

}  // namespace lf::view
