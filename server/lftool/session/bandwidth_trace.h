// Bandwidth traces: a link's rate as a step function of time.
//
// File format (text, one step a line): `t_ms, mbit` — from t_ms (milliseconds
// since the session started) on, the link carries `mbit` megabits per second
// (10^6 bits). Blank lines and lines starting with '#' are ignored; separators
// are a comma and/or spaces. The first step must be at t_ms 0, times strictly
// increasing, rates finite and in (0, 100000]. The last rate holds forever.
//
//   # 25 -> 5 -> 50 Mbit/s
//   0, 25
//   4000, 5
//   8000, 50
#pragma once

#include <string>
#include <vector>

#include "common/util/status.h"

namespace lf::tool {

struct BandwidthStep {
  double t_ms = 0;
  double mbit = 0;
};

class BandwidthTrace {
 public:
  // `name` names the source in errors ("FILE:LINE: ...").
  static StatusOr<BandwidthTrace> Parse(const std::string& text, const std::string& name);
  static StatusOr<BandwidthTrace> Load(const std::string& path);
  static BandwidthTrace Constant(double mbit);

  // The rate in force at t_ms (the first step's for t_ms < 0).
  double MbitAt(double t_ms) const;
  // Bytes per second at t_ms.
  double BytesPerSecondAt(double t_ms) const { return MbitAt(t_ms) * 1e6 / 8.0; }
  const std::vector<BandwidthStep>& steps() const { return steps_; }
  // "25" for a constant trace, "25@0,5@4000,50@8000" otherwise.
  std::string Describe() const;

 private:
  std::vector<BandwidthStep> steps_;
};

}  // namespace lf::tool
