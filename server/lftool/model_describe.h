// `lftool model info`'s kind-specific text about a model's `params`:
// DescribeParams (lftool_model_params.cc) dispatches on the kind to the
// function of that kind's file (lftool_model_2sp.cc, lftool_model_spp.cc).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "common/codec/model_format.h"
#include "common/codec/model_header.pb.h"

namespace lf::tool {

// Returns a JSON object describing `params_bytes` (the serialized kind-specific
// message in ModelHeader.params), or null if nothing is known about it. Errors
// should be reported as {"error": "..."}, not thrown.
nlohmann::json DescribeParams(lf::codec::ModelKind kind, const std::string& params_bytes);
nlohmann::json DescribeTwoSphereParams(const std::string& params_bytes);    // lftool_model_2sp.cc
nlohmann::json DescribeSpherePlaneParams(const std::string& params_bytes);  // lftool_model_spp.cc

}  // namespace lf::tool
