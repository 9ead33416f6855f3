#include "client/lfview/camera_trace.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <system_error>

#include "common/util/file.h"

namespace lf::view {
namespace {

constexpr double kMaxTraceMs = 1e12;
constexpr double kMaxCoordinate = 1e6;

bool Finite3(const glm::dvec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

nlohmann::json Vec(const glm::dvec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); }

// Reads key `key` of `j` as a finite number into *out; else the reason.
std::string Number(const nlohmann::json& j, const char* key, double* out) {
  auto it = j.find(key);
  if (it == j.end()) return std::string("missing key \"") + key + "\"";
  if (!it->is_number()) return std::string("\"") + key + "\" must be a number, got " + it->dump();
  *out = it->get<double>();
  if (!std::isfinite(*out)) return std::string("\"") + key + "\" must be finite";
  return "";
}

std::string Vector(const nlohmann::json& j, const char* key, glm::dvec3* out) {
  auto it = j.find(key);
  if (it == j.end()) return std::string("missing key \"") + key + "\"";
  if (!it->is_array() || it->size() != 3) {
    return std::string("\"") + key + "\" must be an array of 3 numbers, got " + it->dump();
  }
  for (int k = 0; k < 3; ++k) {
    const auto& e = (*it)[k];
    if (!e.is_number()) return std::string("\"") + key + "\" must be an array of 3 numbers, got " + it->dump();
    (*out)[k] = e.get<double>();
    if (!std::isfinite((*out)[k])) return std::string("\"") + key + "\" must be finite";
  }
  return "";
}

}  // namespace

Camera CameraPose::ToCamera(int width, int height) const {
  return Camera::LookAt(eye, target, up, fov_deg, width, height);
}

CameraPose CameraPose::FromCamera(const Camera& c, double t) {
  CameraPose p;
  p.t_ms = t;
  p.eye = c.eye;
  p.target = c.target;
  p.up = c.up;
  p.fov_deg = c.fov_y_deg;
  return p;
}

nlohmann::json CameraPose::ToJson() const {
  nlohmann::json j;
  j["t_ms"] = t_ms;
  j["eye"] = Vec(eye);
  j["target"] = Vec(target);
  j["up"] = Vec(up);
  j["fov_deg"] = fov_deg;
  return j;
}

Status ValidatePose(const CameraPose& p) {
  if (!std::isfinite(p.t_ms) || !Finite3(p.eye) || !Finite3(p.target) || !Finite3(p.up) || !std::isfinite(p.fov_deg)) {
    return Status::InvalidArgument("every value must be finite");
  }
  if (p.t_ms < 0) return Status::InvalidArgument("\"t_ms\" must be >= 0");
  if (p.t_ms > kMaxTraceMs) return Status::InvalidArgument("\"t_ms\" must be <= 1e12");
  for (const glm::dvec3* v : {&p.eye, &p.target, &p.up}) {
    for (int k = 0; k < 3; ++k) {
      if (std::abs((*v)[k]) > kMaxCoordinate) {
        return Status::InvalidArgument("coordinates must be within +-1e6 (the model is the unit sphere)");
      }
    }
  }
  glm::dvec3 d = p.target - p.eye;
  double dl = glm::length(d);
  if (!(dl > 1e-12)) return Status::InvalidArgument("\"eye\" and \"target\" are the same point");
  double ul = glm::length(p.up);
  if (!(ul > 1e-12)) return Status::InvalidArgument("\"up\" has zero length");
  if (glm::length(glm::cross(p.up / ul, d / dl)) < 1e-6) {
    return Status::InvalidArgument("\"up\" is parallel to the view direction (target - eye)");
  }
  if (!(p.fov_deg > 0 && p.fov_deg < 180)) return Status::InvalidArgument("\"fov_deg\" must be in (0, 180)");
  return Status::Ok();
}

StatusOr<CameraTrace> CameraTrace::Parse(std::string_view text, const std::string& name) {
  if (text.size() > kMaxFileBytes) {
    return Status::InvalidArgument(name + ": " + std::to_string(text.size()) + " bytes, more than the " +
                                   std::to_string(kMaxFileBytes) + " a camera trace may have");
  }
  CameraTrace trace;
  size_t pos = 0;
  for (int line_no = 1; pos < text.size(); ++line_no) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    auto fail = [&](const std::string& why) {
      return Status::InvalidArgument(name + ":" + std::to_string(line_no) + ": " + why);
    };
    if (line.size() > kMaxLineBytes) {
      return fail("line of " + std::to_string(line.size()) + " bytes, more than " + std::to_string(kMaxLineBytes));
    }
    if (line.find_first_not_of(" \t\r") == std::string_view::npos) continue;
    nlohmann::json j = nlohmann::json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) return fail("not valid JSON (a malformed or truncated line)");
    if (!j.is_object()) return fail("expected a JSON object, got " + std::string(j.type_name()));
    CameraPose p;
    for (std::string why : {Number(j, "t_ms", &p.t_ms), Vector(j, "eye", &p.eye), Vector(j, "target", &p.target),
                            Vector(j, "up", &p.up), Number(j, "fov_deg", &p.fov_deg)}) {
      if (!why.empty()) return fail(why);
    }
    if (Status s = ValidatePose(p); !s.ok()) return fail(s.message());
    if (!trace.keys_.empty() && !(p.t_ms > trace.keys_.back().t_ms)) {
      return fail("\"t_ms\" " + nlohmann::json(p.t_ms).dump() + " is not after the previous pose's " +
                  nlohmann::json(trace.keys_.back().t_ms).dump() + " (times must be strictly ascending)");
    }
    trace.keys_.push_back(p);
  }
  if (trace.keys_.empty()) return Status::InvalidArgument(name + ": the camera trace has no pose (empty file)");
  return trace;
}

StatusOr<CameraTrace> CameraTrace::Load(const std::string& path) {
  std::error_code ec;
  auto size = std::filesystem::file_size(path, ec);
  if (ec) return Status::IOError(path + ": cannot read the camera trace: " + ec.message());
  if (size > kMaxFileBytes) {
    return Status::InvalidArgument(path + ": " + std::to_string(size) + " bytes, more than the " +
                                   std::to_string(kMaxFileBytes) + " a camera trace may have");
  }
  LF_ASSIGN_OR_RETURN(auto bytes, ReadFileBytes(path));
  return Parse(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path);
}

glm::dvec3 OrthonormalUp(const glm::dvec3& eye, const glm::dvec3& target, const glm::dvec3& up,
                         const glm::dvec3& fallback) {
  glm::dvec3 f = glm::normalize(target - eye);
  for (const glm::dvec3& u : {up, fallback}) {
    glm::dvec3 o = u - glm::dot(u, f) * f;
    double l = glm::length(o);
    if (l > 1e-9 * std::max(1.0, glm::length(u))) return o / l;
  }
  Camera c;
  c.eye = eye;
  c.target = target;
  c.up = up;
  return c.MakeFrame().up;
}

CameraPose CameraTrace::At(double t) const {
  const CameraPose& first = keys_.front();
  const CameraPose& last = keys_.back();
  CameraPose p;
  if (!(t > first.t_ms)) {
    p = first;  // also NaN
  } else if (t >= last.t_ms) {
    p = last;
  } else {
    // First key with time > t; the segment is [b - 1, b].
    auto b = std::upper_bound(keys_.begin(), keys_.end(), t,
                              [](double v, const CameraPose& k) { return v < k.t_ms; });
    const CameraPose& k0 = *(b - 1);
    const CameraPose& k1 = *b;
    double s = (t - k0.t_ms) / (k1.t_ms - k0.t_ms);
    auto mix = [s](const auto& a, const auto& c) { return (1 - s) * a + s * c; };
    p.eye = mix(k0.eye, k1.eye);
    p.target = mix(k0.target, k1.target);
    p.up = mix(k0.up, k1.up);
    p.fov_deg = mix(k0.fov_deg, k1.fov_deg);
    if (glm::length(p.target - p.eye) < 1e-12) p.target = k0.target, p.eye = k0.eye;  // eye crossed target
    p.up = OrthonormalUp(p.eye, p.target, p.up, k0.up);
    p.t_ms = t;
    return p;
  }
  p.up = OrthonormalUp(p.eye, p.target, p.up, p.up);
  p.t_ms = t;
  return p;
}

}  // namespace lf::view
