#include "client/lfview/camera_trace_gen.h"

#include <algorithm>
#include <cmath>
#include <functional>

namespace lf::view {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Eye on the sphere of `distance` about `centre` at yaw (about +y, 0 = +z)
// and pitch (elevation), degrees.
glm::dvec3 Spherical(const glm::dvec3& centre, double distance, double yaw_deg, double pitch_deg) {
  double y = yaw_deg * kDeg, p = pitch_deg * kDeg;
  return centre + distance * glm::dvec3(std::sin(y) * std::cos(p), std::sin(p), std::cos(y) * std::cos(p));
}

CameraPose Pose(double t, const glm::dvec3& eye, const glm::dvec3& target, double fov) {
  CameraPose p;
  p.t_ms = t;
  p.eye = eye;
  p.target = target;
  p.up = OrthonormalUp(eye, target, glm::dvec3(0, 1, 0), glm::dvec3(0, 0, -1));
  p.fov_deg = fov;
  return p;
}

std::vector<CameraPose> Sample(double duration, double rate_hz, const std::function<CameraPose(double)>& f) {
  std::vector<CameraPose> keys;
  double step = 1000.0 / rate_hz;
  long n = static_cast<long>(std::ceil(duration / step - 1e-9));
  for (long i = 0; i <= n; ++i) keys.push_back(f(std::min(duration, i * step)));
  return keys;
}

CameraPose SlowOrbit(double t, double duration) {
  double u = t / duration;
  glm::dvec3 eye = Spherical({0, 0, 0}, 3.0, 30.0 + 360.0 * u, 20.0 + 10.0 * std::sin(2 * M_PI * u));
  return Pose(t, eye, {0, 0, 0}, 40);
}

CameraPose CloseInspect(double t, double duration) {
  double u = t / duration;
  glm::dvec3 target(0.15 * std::sin(2 * M_PI * u), 0.1 * std::sin(4 * M_PI * u), 0.0);
  double distance = 1.45 + 0.12 * std::sin(2 * M_PI * u);
  glm::dvec3 eye = Spherical({0, 0, 0}, distance, 30.0 + 40.0 * std::sin(2 * M_PI * u), 10.0 + 10.0 * std::sin(M_PI * u));
  return Pose(t, eye, target, 40);
}

// Head turns: hold, swing, hold, ...; the swing angle eases with smoothstep.
constexpr double kTurnEye = 1.3, kTurnHalfDeg = 45, kSwingMs = 200, kHoldMs = 2500;

double TurnYawDeg(double t) {
  double period = kHoldMs + kSwingMs;
  long k = static_cast<long>(std::floor(t / period));
  double in = t - k * period;
  double from = (k % 2 == 0) ? -kTurnHalfDeg : kTurnHalfDeg;
  if (in <= kHoldMs) return from;
  double s = (in - kHoldMs) / kSwingMs;
  s = s * s * (3 - 2 * s);
  return from + (-2 * from) * s;
}

CameraPose HeadTurn(double t) {
  glm::dvec3 eye(0, 0, kTurnEye);
  double a = TurnYawDeg(t) * kDeg;
  glm::dvec3 dir(std::sin(a), 0, -std::cos(a));  // yaw about +y from "towards the centre"
  return Pose(t, eye, eye + kTurnEye * dir, 40);
}

std::vector<CameraPose> HeadTurns(double duration) {
  // Keys at the ends of every hold and every 10 ms within a swing.
  std::vector<double> times;
  double period = kHoldMs + kSwingMs;
  for (double start = 0; start < duration; start += period) {
    times.push_back(start);
    for (double s = kHoldMs; s < period; s += 10) times.push_back(start + s);
  }
  times.push_back(duration);
  std::vector<CameraPose> keys;
  for (double t : times) {
    if (t > duration || (!keys.empty() && !(t > keys.back().t_ms))) continue;
    keys.push_back(HeadTurn(t));
  }
  return keys;
}

}  // namespace

std::vector<std::string> TraceKinds() { return {"slow-orbit", "close-inspect", "head-turns"}; }

StatusOr<std::vector<CameraPose>> GenerateTrace(const TraceSpec& spec) {
  double duration = spec.duration_ms;
  if (duration == 0) {
    duration = spec.kind == "slow-orbit" ? 20000 : spec.kind == "close-inspect" ? 15000 : 16000;
  }
  if (!(duration >= 100 && duration <= 3600000)) {
    return Status::InvalidArgument("--duration-ms must be in [100, 3600000]");
  }
  if (!(spec.rate_hz >= 1 && spec.rate_hz <= 1000)) return Status::InvalidArgument("--rate-hz must be in [1, 1000]");
  if (spec.kind == "slow-orbit") {
    return Sample(duration, spec.rate_hz, [&](double t) { return SlowOrbit(t, duration); });
  }
  if (spec.kind == "close-inspect") {
    return Sample(duration, spec.rate_hz, [&](double t) { return CloseInspect(t, duration); });
  }
  if (spec.kind == "head-turns") return HeadTurns(duration);
  return Status::InvalidArgument("unknown trace kind '" + spec.kind + "' (slow-orbit, close-inspect or head-turns)");
}

}  // namespace lf::view
