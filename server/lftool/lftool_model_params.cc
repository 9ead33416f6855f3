// `lftool model info`'s kind-specific description: dispatches on the model
// kind to the function of that kind's file (model_describe.h).
#include "server/lftool/model_describe.h"

namespace lf::tool {

nlohmann::json DescribeParams(lf::codec::ModelKind kind, const std::string& params_bytes) {
  switch (kind) {
    case lf::codec::ModelKind::kTwoSphere: return DescribeTwoSphereParams(params_bytes);
    case lf::codec::ModelKind::kSpherePlane: return DescribeSpherePlaneParams(params_bytes);
  }
  return nullptr;
}

}  // namespace lf::tool
