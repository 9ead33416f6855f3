// A perspective pinhole camera, shared by the ray-to-sphere raster, the
// ground-truth ray tracer and every light-field renderer, so that all of them
// see exactly the same ray through pixel (x, y).
//
// Conventions: right-handed world; the camera looks from `eye` towards `target`
// with `up` roughly up. Pixel (0, 0) is the top-left of the image; the ray of
// pixel (x, y) goes through its centre (x + 0.5, y + 0.5). `fov_y_deg` is the
// full vertical field of view; pixels are square.
#pragma once

#include <cmath>

#include <glm/glm.hpp>

namespace lf {

struct Camera {
  glm::dvec3 eye{0, 0, 3};
  glm::dvec3 target{0, 0, 0};
  glm::dvec3 up{0, 1, 0};
  double fov_y_deg = 40.0;
  int width = 300;
  int height = 300;

  // The camera at `eye` looking at `target` with `up` roughly up, a vertical field of
  // view of `fov_y_deg` degrees and a width x height image (checked by MakeFrame's
  // REQUIRES, not here).
  static Camera LookAt(const glm::dvec3& eye, const glm::dvec3& target, const glm::dvec3& up, double fov_y_deg,
                       int width, int height) {
    return Camera{eye, target, up, fov_y_deg, width, height};
  }

  // Orthonormal frame: forward (towards target), right, true up.
  struct Frame {
    glm::dvec3 forward, right, up;
    double tan_half_y, tan_half_x;
  };
  // REQUIRES: eye != target, up not parallel to the view direction, 0 < fov < 180.
  Frame MakeFrame() const {
    Frame f;
    f.forward = glm::normalize(target - eye);
    glm::dvec3 u = up;
    if (std::abs(glm::dot(glm::normalize(u), f.forward)) > 0.999999) u = std::abs(f.forward.y) < 0.9 ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
    f.right = glm::normalize(glm::cross(f.forward, u));
    f.up = glm::cross(f.right, f.forward);
    f.tan_half_y = std::tan(fov_y_deg * M_PI / 360.0);
    f.tan_half_x = f.tan_half_y * static_cast<double>(width) / static_cast<double>(height);
    return f;
  }
  // Unnormalised direction of the ray through the image point (px, py) in pixel
  // units (pixel centres at x + 0.5).
  static glm::dvec3 Direction(const Frame& f, int width, int height, double px, double py) {
    double sx = (2.0 * px / width - 1.0) * f.tan_half_x;
    double sy = (1.0 - 2.0 * py / height) * f.tan_half_y;
    return f.forward + sx * f.right + sy * f.up;
  }
  glm::dvec3 PixelDirection(const Frame& f, int x, int y) const {
    return Direction(f, width, height, x + 0.5, y + 0.5);
  }
  // Inverse: the image point (pixel units) where direction d projects; false if
  // d points behind the camera.
  static bool Project(const Frame& f, int width, int height, const glm::dvec3& d, double* px, double* py) {
    double z = glm::dot(d, f.forward);
    if (!(z > 0)) return false;
    double sx = glm::dot(d, f.right) / (z * f.tan_half_x);
    double sy = glm::dot(d, f.up) / (z * f.tan_half_y);
    *px = (sx + 1.0) * 0.5 * width;
    *py = (1.0 - sy) * 0.5 * height;
    return true;
  }
};

}  // namespace lf
