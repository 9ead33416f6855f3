// The headless (and optional window) JSON log: one JSON object per line per
// frame, flushed after every line so a killed viewer leaves whole lines only.
//
// Keys of every line (FrameRecord):
//   frame            0-based frame number
//   t_ms             milliseconds since the connection was opened
//   levels_complete  levels of the model completely received
//   bytes_received   payload bytes received on the stream so far
//   depth            detail the controller chose (SPP: pencil level, fraction =
//                    share of pencils refined one level deeper; 2SP: level with
//                    the resolution tied to it)
//   level            the deepest level drawn (integer)
//   kernel           reconstruction kernel name
//   frame_ms         measured drawing time of the frame (incl. --simulate-cost)
//   target_ms        1000 / --target-fps
//   units            the cost model's units for the frame drawn
//   ms_per_unit      the controller's calibration after this frame
//   sim_factor       --simulate-cost factor in force
//   renderer         "gl-egl", "gl-window" or "cpu"
//   path             how the frame was drawn: "gpu-triangles" (SPP, every
//                    kernel, drawn by the GPU), "cpu-image" / "cpu-image-scaled"
//                    (a CPU renderer's image as a texture), "cpu" (no GL)
//   kind, model      "2sp" / "spp" and the catalog name
//   depth_correction whether SPP depth correction was on
//   depth_correct    the same (the key the controller's choice is read by:
//                    with --kernel auto it picks depth, kernel and this)
//   complete         the stream has finished (every chunk received)
#pragma once

#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "common/util/status.h"

namespace lf::view {

struct FrameRecord {
  long long frame = 0;
  double t_ms = 0;
  int levels_complete = 0;
  unsigned long long bytes_received = 0;
  double depth = 0;
  int level = 0;
  std::string kernel;
  double frame_ms = 0;
  double target_ms = 0;
  double units = 0;
  double ms_per_unit = 0;
  double sim_factor = 1;
  std::string renderer;
  std::string path;
  std::string kind;
  std::string model;
  bool depth_correction = false;
  bool complete = false;

  nlohmann::json ToJson() const;
};

class FrameLog {
 public:
  FrameLog() = default;
  ~FrameLog();
  FrameLog(const FrameLog&) = delete;
  FrameLog& operator=(const FrameLog&) = delete;

  // Creates or truncates `path`. IOError naming the path on failure.
  Status Open(const std::string& path);
  bool is_open() const { return file_ != nullptr; }
  Status Write(const FrameRecord& r);
  Status Close();

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
};

}  // namespace lf::view
