// Orbit / zoom / pan camera control producing an lf::Camera.
//
// The camera looks at `target` from `distance` along the direction given by
// yaw (about +y, 0 = looking from +z) and pitch (elevation, +90 = from +y).
// Units: the model lives in the unit sphere, so distance is in sphere radii;
// it is kept in [kMinDistance, kMaxDistance] so the eye stays outside the
// sphere (a light field of lines meeting the sphere is only defined there).
#pragma once

#include <string>

#include "common/geometry/camera.h"
#include "common/util/status.h"

namespace lf::view {

class OrbitCamera {
 public:
  static constexpr double kMinDistance = 1.25;
  static constexpr double kMaxDistance = 50.0;
  static constexpr double kMaxPitch = 89.0;

  double yaw_deg = 30.0;
  double pitch_deg = 20.0;
  double distance = 3.0;
  glm::dvec3 target{0, 0, 0};
  double fov_y_deg = 40.0;

  // Mouse drag by (dx, dy) pixels: 0.3 degrees per pixel.
  void Orbit(double dx, double dy);
  // Scroll `steps` notches: each scales the distance by 0.9 (in) or 1/0.9 (out).
  void Zoom(double steps);
  // Drag the target by (dx, dy) pixels of a view `height` pixels tall, so the
  // point under the cursor stays under it. The target stays within the sphere.
  void Pan(double dx, double dy, int height);
  // Clamps every field into range (NaN -> default).
  void Normalize();

  glm::dvec3 Eye() const;
  Camera ToCamera(int width, int height) const;
};

enum class CameraPath { kFixed, kOrbit };
StatusOr<CameraPath> ParseCameraPath(const std::string& name);
// The camera of frame `frame` of `frames` on `path`, starting from `start`:
// kFixed keeps it, kOrbit turns the yaw once around over the run (at least 90
// frames per turn, so short runs do not spin) and bobs the pitch by 15 deg.
OrbitCamera CameraOnPath(CameraPath path, const OrbitCamera& start, long long frame, long long frames);

}  // namespace lf::view
