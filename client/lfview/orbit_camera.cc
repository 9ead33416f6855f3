#include "client/lfview/orbit_camera.h"

#include <algorithm>
#include <cmath>

namespace lf::view {

void OrbitCamera::Orbit(double dx, double dy) {
  yaw_deg -= 0.3 * dx;
  pitch_deg += 0.3 * dy;
  Normalize();
}

void OrbitCamera::Zoom(double steps) {
  distance *= std::pow(0.9, steps);
  Normalize();
}

void OrbitCamera::Pan(double dx, double dy, int height) {
  if (height <= 0) return;
  Camera cam = ToCamera(height, height);
  Camera::Frame f = cam.MakeFrame();
  // World units per pixel at the target's depth.
  double per_px = 2.0 * distance * f.tan_half_y / height;
  target += (-dx * per_px) * f.right + (dy * per_px) * f.up;
  Normalize();
}

void OrbitCamera::Normalize() {
  auto fix = [](double v, double def) { return std::isfinite(v) ? v : def; };
  yaw_deg = std::fmod(fix(yaw_deg, 30.0), 360.0);
  pitch_deg = std::clamp(fix(pitch_deg, 20.0), -kMaxPitch, kMaxPitch);
  distance = std::clamp(fix(distance, 3.0), kMinDistance, kMaxDistance);
  fov_y_deg = std::clamp(fix(fov_y_deg, 40.0), 1.0, 120.0);
  for (int i = 0; i < 3; ++i) target[i] = fix(target[i], 0.0);
  double len = glm::length(target);
  if (len > 0.9) target *= 0.9 / len;
}

glm::dvec3 OrbitCamera::Eye() const {
  double yaw = yaw_deg * M_PI / 180.0, pitch = pitch_deg * M_PI / 180.0;
  glm::dvec3 dir(std::sin(yaw) * std::cos(pitch), std::sin(pitch), std::cos(yaw) * std::cos(pitch));
  return target + distance * dir;
}

Camera OrbitCamera::ToCamera(int width, int height) const {
  return Camera::LookAt(Eye(), target, glm::dvec3(0, 1, 0), fov_y_deg, width, height);
}

StatusOr<CameraPath> ParseCameraPath(const std::string& name) {
  if (name == "fixed") return CameraPath::kFixed;
  if (name == "orbit") return CameraPath::kOrbit;
  return Status::InvalidArgument("--camera-path: unknown path '" + name + "' (fixed or orbit)");
}

OrbitCamera CameraOnPath(CameraPath path, const OrbitCamera& start, long long frame, long long frames) {
  OrbitCamera c = start;
  if (path == CameraPath::kOrbit) {
    double period = static_cast<double>(std::max<long long>(frames, 90));
    double t = static_cast<double>(frame) / period;
    c.yaw_deg = start.yaw_deg + 360.0 * t;
    c.pitch_deg = start.pitch_deg + 15.0 * std::sin(2.0 * M_PI * t);
    c.Normalize();
  }
  return c;
}

}  // namespace lf::view
