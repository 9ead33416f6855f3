// lftool render for 2SP models (render_hooks.h): the common camera/output flags
// plus --levels K (use only the first K levels: a progressive prefix),
// --kernel constant|linear and --no-prefilter.
//
//   lftool render m.lfm --eye 2,1,2 --look 0,0,0 --fov 40 --width 300 --height 300
//                 --kernel linear --levels 3 --out frame.png
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/model/two_sphere.h"
#include "common/render/image_io.h"
#include "common/render/render_2sp.h"
#include "server/lftool/render_hooks.h"

namespace lf::tool {

int RenderModel2sp(const std::string& model_path, int argc, char** argv) {
  Flags flags("lftool render (2SP model)",
              "Renders a two-sphere light-field model from a perspective camera (CPU, all cores).");
  RenderRequest req;
  AddRenderFlags(&flags, &req);
  std::vector<std::string> positional;
  flags.AllowPositional("MODEL", &positional);
  int levels = -1, repeat = 1;
  std::string kernel = "constant";
  bool no_prefilter = false;
  double footprint = 1.0;
  flags.Add("--levels", &levels, "use only the first K levels (a progressive prefix; default all)");
  flags.AddChoice("--kernel", &kernel, {"constant", "linear"}, "reconstruction kernel");
  flags.Add("--no-prefilter", &no_prefilter, "always look up the deepest level (no footprint-matched level)");
  flags.Add("--footprint-scale", &footprint, "scale of the pixel footprint that picks the level (> 1: coarser)");
  flags.Add("--repeat", &repeat, "render this many times and report the mean time");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  auto usage = [](const std::string& m) {
    std::fprintf(stderr, "lftool render: %s\n", m.c_str());
    return 2;
  };
  if (req.out.empty()) return usage("--out FILE.png|FILE.exr is required");
  if (flags.WasSet("--levels") && (levels < 1 || levels > model::kMaxTwoSphereLevel + 1))
    return usage("--levels must be in 1.." + std::to_string(model::kMaxTwoSphereLevel + 1));
  if (!(footprint > 0)) return usage("--footprint-scale must be > 0");
  if (repeat < 1 || repeat > 10000) return usage("--repeat must be in 1..10000");
  StatusOr<Camera> cam = req.MakeCamera();
  if (!cam.ok()) return usage(cam.status().message());
  auto t0 = std::chrono::steady_clock::now();
  // Decoding only the first K levels is exactly what a streaming client holds.
  StatusOr<model::TwoSphereModel> m = model::LoadTwoSphere(model_path, levels);
  if (!m.ok()) {
    std::fprintf(stderr, "lftool render: %s\n", m.status().ToString().c_str());
    return 1;
  }
  auto t1 = std::chrono::steady_clock::now();
  TwoSphereRenderer renderer(*m);
  TwoSphereRenderOptions o;
  o.kernel = kernel == "linear" ? TwoSphereKernel::kLinear : TwoSphereKernel::kConstant;
  o.levels = levels;
  o.prefilter = !no_prefilter;
  o.footprint_scale = footprint;
  o.threads = req.threads;
  Image img;
  TwoSphereRenderStats st;
  auto t2 = std::chrono::steady_clock::now();
  for (int i = 0; i < repeat; ++i) renderer.Render(*cam, o, &img, &st);
  auto t3 = std::chrono::steady_clock::now();
  if (Status s = WriteImage(req.out, img); !s.ok()) {
    std::fprintf(stderr, "lftool render: %s\n", s.ToString().c_str());
    return 1;
  }
  double render_s = std::chrono::duration<double>(t3 - t2).count() / repeat;
  if (req.json) {
    nlohmann::json j = {{"kind", "2sp"},
                        {"model", model_path},
                        {"out", req.out},
                        {"width", cam->width},
                        {"height", cam->height},
                        {"kernel", kernel},
                        {"levels_held", m->levels_held()},
                        {"levels", levels},
                        {"prefilter", !no_prefilter},
                        {"pixels_hit", st.pixels_hit},
                        {"lookups", st.lookups},
                        {"mean_level", st.mean_level},
                        {"deepest_level", st.deepest_level},
                        {"load_seconds", std::chrono::duration<double>(t1 - t0).count()},
                        {"render_seconds", render_s},
                        {"frames_per_second", 1.0 / std::max(render_s, 1e-9)}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::fprintf(stderr, "lftool render: %s: %dx%d %s, %d levels, %.4f s -> %s\n", model_path.c_str(), cam->width,
                 cam->height, kernel.c_str(), m->levels_held(), render_s, req.out.c_str());
  }
  return 0;
}

}  // namespace lf::tool
