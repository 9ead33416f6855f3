// Camera traces: a recorded camera path that lfview replays (--camera-trace)
// or records (--record-camera), and that lftool can re-render as ground truth.
//
// Format: JSON lines, one pose per line, t_ms strictly ascending:
//   {"t_ms": 0, "eye": [x, y, z], "target": [x, y, z], "up": [x, y, z], "fov_deg": 40}
//   t_ms     milliseconds on lfview's clock (the log's t_ms: from the moment
//            lfview starts connecting to the server), >= 0
//   eye      eye position, model unit-sphere frame (lftool truth/render --eye)
//   target   point looked at (--look / --target); != eye
//   up       up direction, nonzero and not parallel to target - eye
//   fov_deg  full vertical field of view, degrees, in (0, 180)
// Other keys are ignored, so an lfview --json-log is itself a valid trace.
// Blank lines are skipped; a file with no pose is an error.
//
// Replay (CameraTrace::At): before the first key the first pose, after the
// last key the last pose; in between eye, target and fov_deg are linear in
// time and up is linear then re-orthonormalised against the interpolated
// view direction (unit length, perpendicular to target - eye).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/geometry/camera.h"
#include "common/util/status.h"

namespace lf::view {

struct CameraPose {
  double t_ms = 0;
  glm::dvec3 eye{0, 0, 3};
  glm::dvec3 target{0, 0, 0};
  glm::dvec3 up{0, 1, 0};
  double fov_deg = 40;

  // Camera for a width x height image.
  Camera ToCamera(int width, int height) const;
  static CameraPose FromCamera(const Camera& c, double t_ms);
  // {"t_ms":..,"eye":[..],"target":[..],"up":[..],"fov_deg":..} (full precision).
  nlohmann::json ToJson() const;
};

// InvalidArgument naming the problem (non-finite, eye == target, zero or
// parallel up, fov out of (0, 180), negative t_ms), or OK.
Status ValidatePose(const CameraPose& p);

class CameraTrace {
 public:
  // Caps on outside data: larger files or lines are rejected before parsing.
  static constexpr size_t kMaxFileBytes = size_t{256} << 20;
  static constexpr size_t kMaxLineBytes = size_t{64} << 10;

  // Parses the text of a trace; errors are InvalidArgument "NAME:LINE: why".
  static StatusOr<CameraTrace> Parse(std::string_view text, const std::string& name);
  // Reads and parses `path` (IOError naming the path if unreadable).
  static StatusOr<CameraTrace> Load(const std::string& path);

  // The pose at time t_ms (see the header comment). REQUIRES: !keys().empty().
  CameraPose At(double t_ms) const;
  const std::vector<CameraPose>& keys() const { return keys_; }
  double duration_ms() const { return keys_.empty() ? 0 : keys_.back().t_ms; }

 private:
  std::vector<CameraPose> keys_;
};

// Unit up perpendicular to target - eye, from `up`; falls back to `fallback`
// and then to Camera's own choice when `up` is (nearly) parallel or zero.
glm::dvec3 OrthonormalUp(const glm::dvec3& eye, const glm::dvec3& target, const glm::dvec3& up,
                         const glm::dvec3& fallback);

}  // namespace lf::view
