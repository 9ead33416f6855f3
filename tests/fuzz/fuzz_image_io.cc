// Fuzz target: common/render/image_io.h ReadImage (PNG through libpng, OpenEXR
// through Imf::RgbaInputFile on a memory stream). ReadImage reads a path, so
// each input is written to one temporary file per process first.
// Invariants of a success: 1 <= width, height; width * height within
// kMaxImagePixels; 3 floats per pixel.
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "common/render/image_io.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

const std::string& TempPath() {
  static const std::string p = "/tmp/lf_fuzz_image_" + std::to_string(::getpid()) + ".bin";
  return p;
}

struct RemoveAtExit {
  ~RemoveAtExit() { std::remove(TempPath().c_str()); }
} remove_at_exit;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  {
    std::ofstream f(TempPath(), std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  lf::StatusOr<lf::Image> img = lf::ReadImage(TempPath());
  if (!img.ok()) {
    LF_FUZZ_CHECK(img.status().message().find(TempPath()) != std::string::npos);
    return 0;
  }
  LF_FUZZ_CHECK(img->width >= 1 && img->height >= 1);
  LF_FUZZ_CHECK(static_cast<long long>(img->width) * img->height <= lf::kMaxImagePixels);
  LF_FUZZ_CHECK(img->rgb.size() == img->pixel_count() * 3);
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  const std::string dir = "/tmp/lf_fuzz_seed_" + std::to_string(::getpid());
  for (auto [w, h] : {std::pair{4, 3}, std::pair{1, 1}, std::pair{17, 9}}) {
    lf::Image img(w, h);
    for (size_t i = 0; i < img.rgb.size(); ++i) img.rgb[i] = static_cast<float>(i % 7) / 6.0f;
    for (const char* ext : {".png", ".exr"}) {
      const std::string path = dir + ext;
      if (!lf::WriteImage(path, img).ok()) continue;
      std::ifstream f(path, std::ios::binary);
      seeds.emplace_back(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
      std::remove(path.c_str());
    }
  }
  return seeds;
}
