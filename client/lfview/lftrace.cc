// lftrace: writes and checks lfview camera traces (camera_trace.h).
//
//   lftrace generate slow-orbit -o tools/eval/traces/slow-orbit.jsonl
//   lftrace check FILE            # validates; prints poses, duration, bounds
#include <cstdint>
#include <cstdio>
#include <span>
#include <exception>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/lfview/camera_trace.h"
#include "client/lfview/camera_trace_gen.h"
#include "common/util/file.h"
#include "common/util/flags.h"

namespace {

int Generate(int argc, char** argv) {
  lf::view::TraceSpec spec;
  std::string out;
  std::vector<std::string> pos;
  lf::Flags f("lftrace generate", "Writes a camera trace of one kind: slow-orbit, close-inspect, head-turns\n"
                                  "(client/lfview/camera_trace_gen.h describes each).");
  f.AllowPositional("KIND", &pos);
  f.Add("-o,--out", &out, "trace file to write (JSON lines)");
  f.Add("--duration-ms", &spec.duration_ms, "length of the trace (0: the kind's default)");
  f.Add("--rate-hz", &spec.rate_hz, "keys per second (slow-orbit, close-inspect)");
  f.Require("--out");
  if (int rc = f.ParseOrExit(argc, argv, 2); rc >= 0) return rc;
  if (pos.size() != 1) {
    std::fprintf(stderr, "lftrace generate: expected one KIND (slow-orbit, close-inspect, head-turns)\n");
    return 2;
  }
  spec.kind = pos[0];
  auto keys = lf::view::GenerateTrace(spec);
  if (!keys.ok()) {
    std::fprintf(stderr, "lftrace generate: %s\n", keys.status().message().c_str());
    return 2;
  }
  std::string text;
  for (const auto& k : *keys) text += k.ToJson().dump() + "\n";
  // All or nothing: the old file stays if writing fails.
  lf::Status s = lf::WriteFileAtomic(out, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(text.data()),
                                                                   text.size()));
  if (!s.ok()) {
    std::fprintf(stderr, "lftrace generate: %s\n", s.message().c_str());
    return 1;
  }
  // Round trip: what was written must parse.
  auto back = lf::view::CameraTrace::Load(out);
  if (!back.ok()) {
    std::fprintf(stderr, "lftrace generate: internal error: %s\n", back.status().message().c_str());
    return 1;
  }
  return 0;
}

int Check(int argc, char** argv) {
  std::vector<std::string> pos;
  lf::Flags f("lftrace check", "Validates a camera trace and prints one JSON summary line.");
  f.AllowPositional("FILE", &pos);
  if (int rc = f.ParseOrExit(argc, argv, 2); rc >= 0) return rc;
  if (pos.size() != 1) {
    std::fprintf(stderr, "lftrace check: expected one FILE\n");
    return 2;
  }
  auto t = lf::view::CameraTrace::Load(pos[0]);
  if (!t.ok()) {
    std::fprintf(stderr, "lftrace check: %s\n", t.status().message().c_str());
    return 1;
  }
  double dmin = 1e300, dmax = 0;
  for (const auto& k : t->keys()) {
    double d = glm::length(k.eye);
    dmin = std::min(dmin, d);
    dmax = std::max(dmax, d);
  }
  nlohmann::json j{{"file", pos[0]},
                   {"poses", t->keys().size()},
                   {"first_t_ms", t->keys().front().t_ms},
                   {"duration_ms", t->duration_ms()},
                   {"eye_distance_min", dmin},
                   {"eye_distance_max", dmax}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string cmd = argc > 1 ? argv[1] : "";
    if (cmd == "generate") return Generate(argc, argv);
    if (cmd == "check") return Check(argc, argv);
    std::FILE* to = (cmd == "--help" || cmd == "-h") ? stdout : stderr;
    std::fprintf(to,
                 "Usage: lftrace generate KIND -o FILE [--duration-ms N] [--rate-hz R]\n"
                 "       lftrace check FILE\n\n"
                 "Camera traces for lfview --camera-trace (JSON lines {t_ms, eye, target, up, fov_deg});\n"
                 "KIND: slow-orbit, close-inspect, head-turns. See docs/viewer.md.\n");
    return to == stdout ? 0 : 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lftrace: internal error: %s\n", e.what());
    return 1;
  }
}
