// The background colour of a streamed model, from its header alone (no chunk
// needed): what every renderer shows where the model has nothing. Used for the
// background-only frames of --policy whole-file.
#pragma once

#include <glm/glm.hpp>

#include "common/codec/model_file.h"
#include "common/util/status.h"

namespace lf::view {

// Linear RGB. Corruption if the kind's parameters do not parse.
StatusOr<glm::vec3> ModelBackgroundLinear(const codec::ModelHeader& header);

}  // namespace lf::view
