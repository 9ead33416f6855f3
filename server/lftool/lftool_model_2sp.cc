// `lftool model info`'s description of a 2SP model's params
// (lf.model.TwoSphereParams, common/model/two_sphere.proto).
#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "common/model/two_sphere.h"

namespace lf::tool {

nlohmann::json DescribeTwoSphereParams(const std::string& params_bytes) {
  auto p = model::ParseTwoSphereParams(params_bytes);
  if (!p.ok()) return {{"error", p.status().ToString()}};
  return {{"format_version", p->format_version()},
          {"max_level", p->max_level()},
          {"rays_per_pair", p->rays_per_pair()},
          {"threshold", std::isinf(p->threshold()) ? nlohmann::json("inf") : nlohmann::json(p->threshold())},
          {"seed", p->seed()},
          {"background_rgb", p->background_rgb()},
          {"yuv_weights", {p->weight_y(), p->weight_u(), p->weight_v()}},
          {"block_codebook", p->block_codebook()},
          {"codebook_size_requested", p->codebook_size_requested()},
          {"display_size", p->display_size()},
          {"rays_traced", p->rays_traced()},
          {"rays_uniform_equivalent", p->rays_uniform_equivalent()},
          {"nodes_culled", p->nodes_culled()},
          {"bound_spheres", p->bound_spheres()}};
}

}  // namespace lf::tool
