#include "server/lftool/session/bandwidth_trace.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "common/util/flags.h"
#include "common/util/text.h"

namespace lf::tool {

StatusOr<BandwidthTrace> BandwidthTrace::Parse(const std::string& text, const std::string& name) {
  BandwidthTrace t;
  LF_RETURN_IF_ERROR(ForEachContentLine(text, [&](int line_no, std::string line) -> Status {
    auto err = [&](const std::string& what) {
      return Status::InvalidArgument(name + ":" + std::to_string(line_no) + ": " + what);
    };
    for (char& c : line)
      if (c == ',' || c == '\t') c = ' ';
    std::istringstream fields(line);
    std::vector<std::string> f;
    std::string tok;
    while (fields >> tok) f.push_back(tok);
    if (f.size() != 2) return err("expected 't_ms, mbit', got " + std::to_string(f.size()) + " fields");
    BandwidthStep s;
    if (!ParseDouble(f[0], &s.t_ms) || !std::isfinite(s.t_ms) || s.t_ms < 0)
      return err("t_ms '" + f[0] + "' is not a finite number >= 0");
    if (!ParseDouble(f[1], &s.mbit) || !std::isfinite(s.mbit) || !(s.mbit > 0) || s.mbit > 100000)
      return err("mbit '" + f[1] + "' is not a rate in (0, 100000]");
    if (t.steps_.empty() && s.t_ms != 0) return err("the first step must be at t_ms 0");
    if (!t.steps_.empty() && !(s.t_ms > t.steps_.back().t_ms))
      return err("t_ms " + f[0] + " is not after the previous step's");
    t.steps_.push_back(s);
    return Status::Ok();
  }));
  if (t.steps_.empty()) return Status::InvalidArgument(name + ": no steps (expected lines 't_ms, mbit')");
  return t;
}

StatusOr<BandwidthTrace> BandwidthTrace::Load(const std::string& path) {
  std::ifstream f(path);
  if (!f) return Status::NotFound(path + ": cannot open bandwidth trace");
  std::stringstream ss;
  ss << f.rdbuf();
  if (f.bad()) return Status::IOError(path + ": read error");
  return Parse(ss.str(), path);
}

BandwidthTrace BandwidthTrace::Constant(double mbit) {
  BandwidthTrace t;
  t.steps_.push_back({0, mbit});
  return t;
}

double BandwidthTrace::MbitAt(double t_ms) const {
  double r = steps_.empty() ? 0 : steps_.front().mbit;
  for (const auto& s : steps_) {
    if (s.t_ms > t_ms) break;
    r = s.mbit;
  }
  return r;
}

std::string BandwidthTrace::Describe() const {
  auto num = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return std::string(b);
  };
  if (steps_.size() == 1) return num(steps_[0].mbit);
  std::string o;
  for (size_t i = 0; i < steps_.size(); ++i) {
    if (i) o += ',';
    o += num(steps_[i].mbit);
    o += '@';
    o += num(steps_[i].t_ms);
  }
  return o;
}

}  // namespace lf::tool
