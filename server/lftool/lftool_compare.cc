// lftool compare A B [--json]: PSNR and SSIM between two images (PNG or EXR).
// Metric definitions: common/render/metrics.h.
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/render/image_io.h"
#include "common/render/metrics.h"
#include "common/util/flags.h"
#include "server/lftool/commands.h"

namespace lf::tool {

int RunCompare(int argc, char** argv) {
  Flags flags("lftool compare",
              "PSNR (dB) and SSIM between two images of the same size (PNG or EXR), on\n"
              "sRGB-encoded values clamped to [0, 1]; SSIM on luma, 11x11 Gaussian window.\n"
              "Identical images report psnr_db = 99 (the cap) and psnr_capped = true.");
  bool json = false;
  std::vector<std::string> files;
  flags.Add("--json", &json, "print one JSON object: psnr_db, ssim, mse, width, height, psnr_capped");
  flags.AllowPositional("A B", &files);
  flags.RequirePositional(2, "two image files");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  StatusOr<Image> a = ReadImage(files[0]);
  if (!a.ok()) {
    std::fprintf(stderr, "lftool compare: %s\n", a.status().ToString().c_str());
    return 1;
  }
  StatusOr<Image> b = ReadImage(files[1]);
  if (!b.ok()) {
    std::fprintf(stderr, "lftool compare: %s\n", b.status().ToString().c_str());
    return 1;
  }
  StatusOr<ImageComparison> c = CompareImages(*a, *b);
  if (!c.ok()) {
    std::fprintf(stderr, "lftool compare: %s vs %s: %s\n", files[0].c_str(), files[1].c_str(),
                 c.status().message().c_str());
    return 1;
  }
  if (json) {
    nlohmann::json j = {{"a", files[0]},         {"b", files[1]},      {"width", c->width},
                        {"height", c->height},   {"mse", c->mse},      {"psnr_db", c->psnr_db},
                        {"psnr_capped", c->psnr_capped}, {"ssim", c->ssim}};
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%dx%d  psnr_db %.3f%s  ssim %.5f  mse %.6g\n", c->width, c->height, c->psnr_db,
                c->psnr_capped ? " (capped: identical or nearly)" : "", c->ssim, c->mse);
  }
  return 0;
}

}  // namespace lf::tool
