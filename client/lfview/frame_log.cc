#include "client/lfview/frame_log.h"

#include <cerrno>
#include <cmath>
#include <cstring>

namespace lf::view {
namespace {
// JSON has no NaN/inf: write null instead.
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
double Round(double v, double q) { return std::isfinite(v) ? std::round(v / q) * q : v; }
}  // namespace

nlohmann::json FrameRecord::ToJson() const {
  nlohmann::json j;
  j["frame"] = frame;
  j["t_ms"] = Num(Round(t_ms, 0.01));
  j["levels_complete"] = levels_complete;
  j["bytes_received"] = bytes_received;
  j["depth"] = Num(Round(depth, 0.001));
  j["level"] = level;
  j["kernel"] = kernel;
  j["frame_ms"] = Num(Round(frame_ms, 0.001));
  j["update_ms"] = Num(Round(update_ms, 0.001));
  j["decoding"] = decoding;
  j["target_ms"] = Num(Round(target_ms, 0.001));
  j["units"] = Num(Round(units, 0.01));
  j["ms_per_unit"] = Num(ms_per_unit);
  j["sim_factor"] = Num(sim_factor);
  j["renderer"] = renderer;
  j["path"] = path;
  j["kind"] = kind;
  j["model"] = model;
  j["depth_correction"] = depth_correction;
  j["depth_correct"] = depth_correction;
  j["complete"] = complete;
  // Full precision: the camera must re-render the frame exactly.
  j["eye"] = eye;
  j["target"] = target;
  j["up"] = up;
  j["fov_deg"] = fov_deg;
  j["width"] = width;
  j["height"] = height;
  j["policy"] = policy;
  if (!image.empty()) j["image"] = image;
  return j;
}

JsonLinesWriter::~JsonLinesWriter() { (void)Close(); }

Status JsonLinesWriter::Open(const std::string& path) {
  LF_RETURN_IF_ERROR(Close());
  file_ = std::fopen(path.c_str(), "w");
  if (!file_) return Status::IOError(path + ": cannot create the " + what_ + ": " + std::strerror(errno));
  path_ = path;
  return Status::Ok();
}

Status JsonLinesWriter::WriteLine(const nlohmann::json& j) {
  if (!file_) return Status::Internal("JsonLinesWriter::WriteLine before Open");
  std::string line = j.dump();
  line.push_back('\n');
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fflush(file_) != 0) {
    return Status::IOError(path_ + ": writing the " + what_ + ": " + std::strerror(errno));
  }
  return Status::Ok();
}

Status JsonLinesWriter::Close() {
  if (!file_) return Status::Ok();
  int rc = std::fclose(file_);
  file_ = nullptr;
  if (rc != 0) return Status::IOError(path_ + ": closing the " + what_ + ": " + std::strerror(errno));
  return Status::Ok();
}

}  // namespace lf::view
