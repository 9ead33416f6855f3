// `lftool model info` for SPP models: the SppParams of the header
// (resolution, plane option, layers, adaptive budget, angular bound and
// longitudinal error per level, depth quantisation error, colour coding).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/model/spp.pb.h"
#include "common/model/spp_model.h"
#include "server/lftool/model_describe.h"

namespace lf::tool {

nlohmann::json DescribeSpherePlaneParams(const std::string& params_bytes) {
  model::SppParams p;
  if (!p.ParseFromString(params_bytes)) return {{"error", "SPP parameters do not parse"}};
  nlohmann::json levels = nlohmann::json::array();
  for (const auto& e : p.level_errors())
    levels.push_back({{"level", e.level()},
                      {"leaf_pencils", e.pencils()},
                      {"angular_bound_deg", e.angular_bound_deg()},
                      {"longitudinal_mean", e.longitudinal_mean()},
                      {"longitudinal_max", e.longitudinal_max()},
                      {"depth_rms_mean", e.depth_rms_mean()}});
  int plane = p.plane();
  const char* plane_name = plane >= 1 && plane <= 4 ? model::SppPlaneName(static_cast<model::SppPlane>(plane)) : "unknown";
  return {{"format_version", p.format_version()},
          {"resolution", p.resolution()},
          {"plane", plane_name},
          {"layers", p.layers()},
          {"layer_z", std::vector<double>(p.layer_z().begin(), p.layer_z().end())},
          {"adaptive", p.adaptive()},
          {"max_pencils", p.max_pencils()},
          {"tolerance", p.tolerance()},
          {"max_level", p.max_level()},
          {"leaf_pencils", p.leaf_pencils()},
          {"images", p.images()},
          {"angular_bound_deg", std::vector<double>(p.angular_bound_deg().begin(), p.angular_bound_deg().end())},
          {"levels", levels},
          {"depth_max_error", p.depth_max_error()},
          {"warp_residual", p.warp_residual()},
          {"colour", p.target_psnr() > 0  ? "rate target " + std::to_string(p.target_psnr()) + " dB"
                     : p.max_error() > 0  ? "near-lossless, max error " + std::to_string(p.max_error())
                     : p.quality() > 0    ? "WebP quality " + std::to_string(p.quality())
                                          : std::string("lossless")},
          {"quality", p.quality()},
          {"max_error", p.max_error()},
          {"target_psnr", p.target_psnr()},
          {"background", {p.background_r(), p.background_g(), p.background_b()}}};
}

}  // namespace lf::tool
