// `lftool model info`'s kind-specific description: dispatches on the model
// kind to the function of that kind's part. Each part defines its function (a
// strong symbol) in its own file in this directory:
//   lftool_model_2sp.cc: DescribeTwoSphereParams
//   lftool_model_spp.cc: DescribeSpherePlaneParams
#include "common/codec/model_describe.h"

namespace lf::tool {

__attribute__((weak)) nlohmann::json DescribeTwoSphereParams(const std::string&) { return nullptr; }
__attribute__((weak)) nlohmann::json DescribeSpherePlaneParams(const std::string&) { return nullptr; }

nlohmann::json DescribeParams(lf::codec::ModelKind kind, const std::string& params_bytes) {
  switch (kind) {
    case lf::codec::ModelKind::kTwoSphere: return DescribeTwoSphereParams(params_bytes);
    case lf::codec::ModelKind::kSpherePlane: return DescribeSpherePlaneParams(params_bytes);
  }
  return nullptr;
}

}  // namespace lf::tool
