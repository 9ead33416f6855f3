// The camera traces shipped in tools/eval/traces/ (regenerate them with
// tools/eval/traces/generate.sh, which runs `lftrace generate`). Each is a
// function of time sampled into keys; CameraTrace::At replays it.
//
//   slow-orbit    eye at 3.0 from the centre, one turn of yaw over the
//                 duration (18 deg/s at 20 s), pitch 20 +- 10 deg, looking at
//                 the centre, fov 40
//   close-inspect eye 1.33-1.57 from the centre (1.45 +- 0.12, one cycle),
//                 yaw swaying +-40 deg, pitch 10 +- 10 deg, the target
//                 drifting within 0.15 of the centre: a few degrees per
//                 second, fov 40
//   head-turns    eye fixed at 1.3 from the centre on +z; the view direction
//                 swings 90 deg (yaw -45 <-> +45 about the line to the centre)
//                 within 200 ms (smoothstep), then holds 2.5 s; the model's
//                 sphere (angular radius 50 deg from there) stays in view
#pragma once

#include <string>
#include <vector>

#include "client/lfview/camera_trace.h"
#include "common/util/status.h"

namespace lf::view {

struct TraceSpec {
  std::string kind;         // slow-orbit, close-inspect, head-turns
  double duration_ms = 0;   // 0: the kind's default (20000, 15000, 16000)
  double rate_hz = 30;      // key rate (head-turns: keys at the ends of holds and every 10 ms in a swing)
};

std::vector<std::string> TraceKinds();
// InvalidArgument for an unknown kind, duration outside [100, 3600000] ms or
// rate outside [1, 1000] Hz.
StatusOr<std::vector<CameraPose>> GenerateTrace(const TraceSpec& spec);

}  // namespace lf::view
