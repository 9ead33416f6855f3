// Hook for `lftool model info`: kind-specific text about a model's `params`.
//
// server/lftool/lftool_model.cc has a weak default (returns null). A model kind
// adds its description by defining the strong symbol in a .cc file that is
// linked into lftool directly, i.e. a file in server/lftool/ (for example
// server/lftool/lftool_model_params.cc); a definition inside a static library
// would not be pulled in, because the weak default already satisfies the linker.
// One definition handles every kind (switch on `kind`).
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

}  // namespace lf::tool
