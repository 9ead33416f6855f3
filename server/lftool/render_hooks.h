// The seam between `lftool render` (lftool_render.cc: flags, camera, ground
// truth, output) and the light-field renderers of the 2SP and SPP parts.
//
// `lftool render --model FILE.lfm ...` (or `lftool render FILE.lfm ...`, the
// model as the first argument) reads the model's kind from its fixed header and
// calls RenderModel2sp or RenderModelSpp with the model path and the FULL
// argument list. The renderer parses it itself: AddRenderFlags (the common
// camera/output flags, identical for every renderer), AllowPositional for the
// model, plus its own flags (--levels, --kernel, --depth-correct, --tmax, ...),
// then RenderRequest::MakeCamera(), render, WriteImage(req.out, image).
// Each kind implements its function in its own file: lftool_render_2sp.cc and
// lftool_render_spp.cc.
#pragma once

#include <array>
#include <string>

#include "common/geometry/camera.h"
#include "common/render/image.h"
#include "common/util/flags.h"
#include "common/util/status.h"

namespace lf::tool {

struct RenderRequest {
  std::string scene;   // --scene (ground truth)
  std::string model;   // --model or the positional MODEL
  std::string out;     // --out FILE.png|FILE.exr
  std::array<double, 3> eye{0, 0, 3};
  std::array<double, 3> target{0, 0, 0};
  std::array<double, 3> up{0, 1, 0};
  double fov_deg = 40.0;
  int width = 300, height = 300;
  int threads = 0;      // 0 = all cores
  int supersample = 2;  // ground truth only
  bool json = false;
  // The camera from the flags; InvalidArgument naming the flag if unusable.
  StatusOr<Camera> MakeCamera() const;
  // What every render to a file needs: --out given and a usable camera. On a
  // problem prints "lftool render: ..." and returns false (exit code 2).
  bool OutputCamera(Camera* cam) const;
};

// Registers the common flags on `flags`, bound to `req` (so the model renderers
// accept exactly the same camera and output flags).
void AddRenderFlags(Flags* flags, RenderRequest* req);

// Implemented by the 2SP / SPP parts. argv is the whole `render` argument list
// (argv[0] == "render"). Return the process exit code (0 ok, 1 failure, 2 usage).
int RenderModel2sp(const std::string& model_path, int argc, char** argv);
int RenderModelSpp(const std::string& model_path, int argc, char** argv);

}  // namespace lf::tool
