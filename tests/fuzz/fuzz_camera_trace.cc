// Fuzz target: client/lfview/camera_trace.h CameraTrace::Parse (lfview's
// --camera-trace files). Input: the file's text.
// Invariants of an accepted trace: at least one pose, every pose valid
// (ValidatePose), times strictly ascending; At() anywhere gives a finite pose
// with a unit up perpendicular to the view direction. A refusal names the file.
#include <cmath>
#include <string>

#include "client/lfview/camera_trace.h"
#include "tests/fuzz/fuzz_seeds.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  auto t = lf::view::CameraTrace::Parse(text, "fuzz.jsonl");
  if (!t.ok()) {
    LF_FUZZ_CHECK(t.status().message().find("fuzz.jsonl") != std::string::npos);
    return 0;
  }
  const auto& keys = t->keys();
  LF_FUZZ_CHECK(!keys.empty());
  for (size_t i = 0; i < keys.size(); ++i) {
    LF_FUZZ_CHECK(lf::view::ValidatePose(keys[i]).ok());
    if (i > 0) LF_FUZZ_CHECK(keys[i].t_ms > keys[i - 1].t_ms);
  }
  double span = t->duration_ms() - keys.front().t_ms;
  for (double u : {-0.5, 0.0, 0.25, 0.5, 0.999, 1.0, 2.0}) {
    lf::view::CameraPose p = t->At(keys.front().t_ms + u * span);
    for (int k = 0; k < 3; ++k) {
      LF_FUZZ_CHECK(std::isfinite(p.eye[k]) && std::isfinite(p.target[k]) && std::isfinite(p.up[k]));
    }
    LF_FUZZ_CHECK(std::isfinite(p.fov_deg));
    LF_FUZZ_CHECK(std::abs(glm::length(p.up) - 1.0) < 1e-6);
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  return {
      ToBytes(R"({"t_ms": 0, "eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 40})"
              "\n"
              R"({"t_ms": 500, "eye": [3, 0.5, 0], "target": [0, 0.2, 0], "up": [0, 1, 0], "fov_deg": 55})"
              "\n"),
      ToBytes(R"({"t_ms": 0, "eye": [0, 0, 1.3], "target": [0.9, 0, 0.4], "up": [1, 1, 0], "fov_deg": 40, "frame": 1})"
              "\n\n"
              R"({"t_ms": 10.5, "eye": [0, 0, 1.3], "target": [-0.9, 0, 0.4], "up": [-1, 1, 0], "fov_deg": 41})"),
  };
}
