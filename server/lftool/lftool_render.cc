// lftool render: the ground truth (--scene) or a light-field model (--model),
// from one perspective camera, to PNG or EXR.
//
//   lftool render --scene spheres --eye 2,1,2 --target 0,0,0 --fov 40
//                 --width 300 --height 300 --out truth.png
//   lftool render --model m.lfm --eye ... --out frame.exr [renderer flags]
//
// The model branch dispatches on the model file's kind to RenderModel2sp /
// RenderModelSpp (render_hooks.h: lftool_render_2sp.cc, lftool_render_spp.cc).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/model_format.h"
#include "common/render/image_io.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "server/lftool/commands.h"
#include "server/lftool/render_hooks.h"

namespace lf::tool {

void AddRenderFlags(Flags* f, RenderRequest* r) {
  AddSceneFlag(f, &r->scene, "ground truth");
  f->Add("--model", &r->model, "a light-field model file (.lfm) to render");
  f->Add("-o,--out", &r->out, "output image, .png (sRGB 8-bit) or .exr (linear half)");
  AddCameraPoseFlags(f, &r->eye, &r->target, &r->up, &r->fov_deg);
  AddImageSizeFlags(f, &r->width, &r->height);
  AddWorkerThreadsFlag(f, &r->threads);
  AddSupersampleFlag(f, &r->supersample);
  f->Add("--json", &r->json, "print one JSON object describing the render");
}

bool RenderRequest::OutputCamera(Camera* cam) const {
  if (out.empty()) {
    std::fprintf(stderr, "lftool render: --out FILE.png|FILE.exr is required\n");
    return false;
  }
  StatusOr<Camera> c = MakeCamera();
  if (!c.ok()) {
    std::fprintf(stderr, "lftool render: %s\n", c.status().message().c_str());
    return false;
  }
  *cam = *c;
  return true;
}

StatusOr<Camera> RenderRequest::MakeCamera() const {
  auto finite3 = [](const std::array<double, 3>& a) {
    return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]);
  };
  if (!finite3(eye)) return Status::InvalidArgument("--eye must be finite");
  if (!finite3(target)) return Status::InvalidArgument("--target must be finite");
  if (!finite3(up)) return Status::InvalidArgument("--up must be finite");
  Camera c;
  c.eye = glm::dvec3(eye[0], eye[1], eye[2]);
  c.target = glm::dvec3(target[0], target[1], target[2]);
  c.up = glm::dvec3(up[0], up[1], up[2]);
  if (c.eye == c.target) return Status::InvalidArgument("--eye and --target are the same point");
  if (glm::length(c.up) == 0) return Status::InvalidArgument("--up must not be zero");
  if (!(fov_deg > 0 && fov_deg < 180)) return Status::InvalidArgument("--fov must be in (0, 180) degrees");
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384 ||
      static_cast<long long>(width) * height > kMaxImagePixels)
    return Status::InvalidArgument("--width and --height must be in 1..16384 (and at most " +
                                   std::to_string(kMaxImagePixels) + " pixels)");
  c.fov_y_deg = fov_deg;
  c.width = width;
  c.height = height;
  return c;
}

namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "lftool render: %s\n", s.ToString().c_str());
  return 1;
}

// Reads the model kind from the fixed header (magic, then u32 kind at kOffKind).
StatusOr<codec::ModelKind> PeekModelKind(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound(path + ": cannot open model file");
  uint8_t head[codec::kOffKind + 4];
  if (!in.read(reinterpret_cast<char*>(head), sizeof(head)))
    return Status::Corruption(path + ": too short for a model file header");
  if (std::memcmp(head + codec::kOffMagic, codec::kMagic, sizeof(codec::kMagic)) != 0)
    return Status::Corruption(path + ": not a light-field model file (bad magic)");
  uint32_t kind = uint32_t{head[codec::kOffKind]} | (uint32_t{head[codec::kOffKind + 1]} << 8) |
                  (uint32_t{head[codec::kOffKind + 2]} << 16) | (uint32_t{head[codec::kOffKind + 3]} << 24);
  if (!codec::IsValidKind(kind)) return Status::Corruption(path + ": unknown model kind " + std::to_string(kind));
  return static_cast<codec::ModelKind>(kind);
}

int RenderTruth(const RenderRequest& req, const Camera& cam) {
  if (req.supersample < 1 || req.supersample > 16) return Fail(Status::InvalidArgument("--supersample must be in 1..16"));
  auto t0 = std::chrono::steady_clock::now();
  StatusOr<Scene> scene = LoadScene(req.scene);
  if (!scene.ok()) return Fail(scene.status());
  StatusOr<std::unique_ptr<Tracer>> tracer = Tracer::Create(std::move(scene).value());
  if (!tracer.ok()) return Fail(tracer.status());
  auto t1 = std::chrono::steady_clock::now();
  Image img = RenderGroundTruth(**tracer, cam, req.threads, req.supersample);
  auto t2 = std::chrono::steady_clock::now();
  if (Status s = WriteImage(req.out, img); !s.ok()) return Fail(s);
  double load_s = std::chrono::duration<double>(t1 - t0).count();
  double render_s = std::chrono::duration<double>(t2 - t1).count();
  double rays = static_cast<double>(cam.width) * cam.height * req.supersample * req.supersample;
  if (req.json) {
    nlohmann::json j = {{"kind", "truth"},
                        {"scene", req.scene},
                        {"out", req.out},
                        {"width", cam.width},
                        {"height", cam.height},
                        {"supersample", req.supersample},
                        {"triangles", (*tracer)->stats().triangles},
                        {"load_seconds", load_s},
                        {"render_seconds", render_s},
                        {"primary_rays", rays},
                        {"primary_rays_per_second", rays / std::max(render_s, 1e-9)}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::fprintf(stderr, "lftool render: %s: %dx%d, %d rays/pixel, %.3f s -> %s\n", req.scene.c_str(), cam.width,
                 cam.height, req.supersample * req.supersample, render_s, req.out.c_str());
  }
  return 0;
}

// The model a command line asks for: --model X, --model=X, or a first argument
// that is not a flag. Empty for the ground truth.
std::string FindModelArg(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--model" && i + 1 < argc) return argv[i + 1];
    if (a.rfind("--model=", 0) == 0) return a.substr(8);
  }
  if (argc > 1 && argv[1][0] != '-') return argv[1];
  return "";
}

}  // namespace

int RunRender(int argc, char** argv) {
  std::string model = FindModelArg(argc, argv);
  if (!model.empty()) {
    // Model renderers own flags this file does not know: they parse argv.
    StatusOr<codec::ModelKind> kind = PeekModelKind(model);
    if (!kind.ok()) return Fail(kind.status());
    switch (*kind) {
      case codec::ModelKind::kTwoSphere: return RenderModel2sp(model, argc, argv);
      case codec::ModelKind::kSpherePlane: return RenderModelSpp(model, argc, argv);
    }
    return Fail(Status::Internal("unhandled model kind"));
  }
  Flags flags("lftool render",
              "Renders the ground truth of a scene (--scene: ray-traced with Embree) or a\n"
              "light-field model (--model FILE.lfm, or the model as the first argument)\n"
              "from one perspective camera, to PNG or EXR. Model renderers add their own\n"
              "flags (--levels, --kernel, --depth-correct, ...): see 'lftool render MODEL --help'.");
  RenderRequest req;
  AddRenderFlags(&flags, &req);
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  if (req.scene.empty()) {
    std::fprintf(stderr, "lftool render: give --scene SCENE (ground truth) or --model FILE.lfm\n");
    return 2;
  }
  Camera cam;
  if (!req.OutputCamera(&cam)) return 2;
  return RenderTruth(req, cam);
}

}  // namespace lf::tool
