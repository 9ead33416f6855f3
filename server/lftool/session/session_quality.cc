#include "server/lftool/session/session_quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"

namespace lf::tool {
namespace {

using nlohmann::json;

Status LineError(const std::string& name, int line, const std::string& what) {
  return Status::InvalidArgument(name + ":" + std::to_string(line) + ": " + what);
}

StatusOr<double> Number(const json& j, const char* key, const std::string& name, int line) {
  auto it = j.find(key);
  if (it == j.end()) return LineError(name, line, std::string("missing key '") + key + "'");
  if (!it->is_number()) return LineError(name, line, std::string("'") + key + "' is not a number");
  double v = it->get<double>();
  if (!std::isfinite(v)) return LineError(name, line, std::string("'") + key + "' is not finite");
  return v;
}

StatusOr<glm::dvec3> Vec3(const json& j, const char* key, const std::string& name, int line) {
  auto it = j.find(key);
  if (it == j.end()) return LineError(name, line, std::string("missing key '") + key + "'");
  if (!it->is_array() || it->size() != 3)
    return LineError(name, line, std::string("'") + key + "' is not an array of 3 numbers");
  glm::dvec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!(*it)[i].is_number() || !std::isfinite((*it)[i].get<double>()))
      return LineError(name, line, std::string("'") + key + "' is not an array of 3 finite numbers");
    v[i] = (*it)[i].get<double>();
  }
  return v;
}

StatusOr<LoggedFrame> ParseLine(const std::string& text, const std::string& name, int line) {
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    return LineError(name, line, std::string("not JSON: ") + e.what());
  }
  if (!j.is_object()) return LineError(name, line, "not a JSON object");
  LoggedFrame f;
  LF_ASSIGN_OR_RETURN(double frame, Number(j, "frame", name, line));
  LF_ASSIGN_OR_RETURN(f.t_ms, Number(j, "t_ms", name, line));
  LF_ASSIGN_OR_RETURN(double levels, Number(j, "levels_complete", name, line));
  LF_ASSIGN_OR_RETURN(double bytes, Number(j, "bytes_received", name, line));
  if (frame < 0 || frame != std::floor(frame)) return LineError(name, line, "'frame' is not an integer >= 0");
  if (f.t_ms < 0) return LineError(name, line, "'t_ms' is negative");
  if (levels < 0 || levels > 64 || levels != std::floor(levels))
    return LineError(name, line, "'levels_complete' is not an integer in 0..64");
  if (bytes < 0 || bytes > 1e18) return LineError(name, line, "'bytes_received' is out of range");
  f.frame = static_cast<long long>(frame);
  f.levels_complete = static_cast<int>(levels);
  f.bytes_received = static_cast<unsigned long long>(bytes);
  LF_ASSIGN_OR_RETURN(f.camera.eye, Vec3(j, "eye", name, line));
  LF_ASSIGN_OR_RETURN(f.camera.target, Vec3(j, "target", name, line));
  LF_ASSIGN_OR_RETURN(f.camera.up, Vec3(j, "up", name, line));
  LF_ASSIGN_OR_RETURN(f.camera.fov_y_deg, Number(j, "fov_deg", name, line));
  LF_ASSIGN_OR_RETURN(double w, Number(j, "width", name, line));
  LF_ASSIGN_OR_RETURN(double h, Number(j, "height", name, line));
  if (!(f.camera.fov_y_deg > 0 && f.camera.fov_y_deg < 180)) return LineError(name, line, "'fov_deg' is not in (0, 180)");
  if (w < 1 || w > 16384 || h < 1 || h > 16384 || w != std::floor(w) || h != std::floor(h))
    return LineError(name, line, "'width'/'height' are not integers in 1..16384");
  f.camera.width = static_cast<int>(w);
  f.camera.height = static_cast<int>(h);
  if (f.camera.eye == f.camera.target) return LineError(name, line, "'eye' and 'target' are the same point");
  if (glm::length(f.camera.up) == 0) return LineError(name, line, "'up' is zero");
  if (auto it = j.find("image"); it != j.end() && !it->is_null()) {
    if (!it->is_string()) return LineError(name, line, "'image' is not a string");
    f.image = it->get<std::string>();
    if (f.image.empty() || f.image[0] == '/' || f.image.find("..") != std::string::npos)
      return LineError(name, line, "'image' must be a file name relative to the viewer's --out");
  }
  if (auto it = j.find("policy"); it != j.end() && it->is_string()) f.policy = it->get<std::string>();
  if (auto it = j.find("complete"); it != j.end() && it->is_boolean()) f.complete = it->get<bool>();
  return f;
}

}  // namespace

StatusOr<std::vector<LoggedFrame>> ParseFrameLog(const std::string& text, const std::string& name) {
  std::vector<LoggedFrame> out;
  size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    size_t nl = text.find('\n', pos);
    bool last_unterminated = nl == std::string::npos;
    std::string line = text.substr(pos, last_unterminated ? std::string::npos : nl - pos);
    pos = last_unterminated ? text.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    StatusOr<LoggedFrame> f = ParseLine(line, name, line_no);
    if (!f.ok()) {
      // A viewer killed mid-write leaves a partial last line: not an error.
      if (last_unterminated && f.status().message().find("not JSON") != std::string::npos) break;
      return f.status();
    }
    if (!out.empty() && f->t_ms < out.back().t_ms)
      return LineError(name, line_no, "'t_ms' goes back in time");
    out.push_back(std::move(*f));
  }
  return out;
}

StatusOr<std::vector<LoggedFrame>> LoadFrameLog(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::NotFound(path + ": cannot open the viewer's JSON log");
  std::stringstream ss;
  ss << f.rdbuf();
  return ParseFrameLog(ss.str(), path);
}

std::optional<double> TimeToSustained(const std::vector<QualitySample>& s, double threshold) {
  if (s.empty() || s.back().ssim < threshold) return std::nullopt;
  size_t i = s.size() - 1;
  while (i > 0 && s[i - 1].ssim >= threshold) --i;
  return s[i].t_ms;
}

Recovery Recoveries(const std::vector<QualitySample>& s, double threshold) {
  Recovery r;
  bool reached = false, in_dip = false;
  double dip_start = 0;
  for (const auto& q : s) {
    bool good = q.ssim >= threshold;
    if (!reached) {
      reached = good;
      continue;
    }
    if (!good && !in_dip) {
      in_dip = true;
      dip_start = q.t_ms;
      ++r.dips;
    } else if (good && in_dip) {
      in_dip = false;
      r.max_ms = std::max(r.max_ms, q.t_ms - dip_start);
    }
  }
  r.unrecovered = in_dip;
  return r;
}

double TimeWeightedMean(const std::vector<QualitySample>& s, double end_ms) {
  double sum = 0, total = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    double until = i + 1 < s.size() ? s[i + 1].t_ms : end_ms;
    double dt = std::max(0.0, until - s[i].t_ms);
    sum += s[i].ssim * dt;
    total += dt;
  }
  return total > 0 ? sum / total : NAN;
}

std::vector<size_t> ChooseCompared(size_t n, int stride, int max_count) {
  std::vector<size_t> out;
  if (n == 0) return out;
  size_t step = static_cast<size_t>(std::max(1, stride));
  if (max_count > 0 && (n + step - 1) / step > static_cast<size_t>(max_count))
    step = (n + static_cast<size_t>(max_count) - 1) / static_cast<size_t>(max_count);
  for (size_t i = 0; i < n; i += step) out.push_back(i);
  if (out.back() != n - 1) {
    if (max_count > 0 && out.size() >= static_cast<size_t>(max_count)) out.back() = n - 1;
    else out.push_back(n - 1);
  }
  return out;
}

std::string CameraKey(const Camera& c) {
  char b[512];
  std::snprintf(b, sizeof b, "%a,%a,%a|%a,%a,%a|%a,%a,%a|%a|%dx%d", c.eye.x, c.eye.y, c.eye.z, c.target.x, c.target.y,
                c.target.z, c.up.x, c.up.y, c.up.z, c.fov_y_deg, c.width, c.height);
  return b;
}

StatusOr<std::unique_ptr<GroundTruthCache>> GroundTruthCache::Create(const std::string& scene, int threads,
                                                                     int supersample, size_t max_bytes) {
  if (supersample < 1 || supersample > 16) return Status::InvalidArgument("supersample must be in 1..16");
  LF_ASSIGN_OR_RETURN(Scene s, LoadScene(scene));
  LF_ASSIGN_OR_RETURN(std::unique_ptr<Tracer> t, Tracer::Create(std::move(s)));
  std::unique_ptr<GroundTruthCache> c(new GroundTruthCache());
  c->tracer_ = std::move(t);
  c->threads_ = threads;
  c->supersample_ = supersample;
  c->max_bytes_ = max_bytes;
  return c;
}

const Image& GroundTruthCache::Get(const Camera& camera) {
  ++lookups_;
  std::string key = CameraKey(camera);
  auto it = cache_.find(key);
  if (it != cache_.end()) return it->second;
  Image img = RenderGroundTruth(*tracer_, camera, threads_, supersample_);
  size_t sz = img.rgb.size() * sizeof(float);
  ++renders_;
  // Drop the oldest entries beyond the budget (always keep the new one).
  size_t drop = 0;
  while (drop < order_.size() && bytes_ + sz > max_bytes_) {
    auto old = cache_.find(order_[drop]);
    bytes_ -= old->second.rgb.size() * sizeof(float);
    cache_.erase(old);
    ++drop;
  }
  order_.erase(order_.begin(), order_.begin() + static_cast<std::ptrdiff_t>(drop));
  bytes_ += sz;
  order_.push_back(key);
  return cache_.emplace(key, std::move(img)).first->second;
}

}  // namespace lf::tool
