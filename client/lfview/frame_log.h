// The headless (and optional window) JSON log: one JSON object per line per
// frame, flushed after every line so a killed viewer leaves whole lines only.
//
// Keys of every line (FrameRecord):
//   frame            0-based frame number
//   t_ms             milliseconds from the moment lfview starts connecting to
//                    the server (before the TCP connect of the catalog request
//                    and the handshake) to the moment this frame's camera was
//                    taken, just before it was drawn; the GL context and the
//                    first view's GL setup (done before its stream connects)
//                    are not counted. A --camera-trace is sampled at this time.
//   levels_complete  levels of the model completely received
//   bytes_received   payload bytes received on the stream so far
//   depth            detail the controller chose (SPP: pencil level, fraction =
//                    share of pencils refined one level deeper; 2SP: level with
//                    the resolution tied to it)
//   level            the deepest level drawn (integer)
//   kernel           reconstruction kernel name
//   frame_ms         measured drawing time of the frame (incl. --simulate-cost)
//   update_ms        time the render thread spent bringing the model view up
//                    to date before this frame (handing chunks to the decode
//                    worker, swapping in and uploading what it decoded)
//   decoding         chunks received are not yet all in the drawn model
//                    (the decode worker or the upload is behind)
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
//   complete         the stream has finished (every chunk received) and every
//                    chunk is decoded into the model drawn
//   eye, target, up  the frame's camera, model unit-sphere frame (as lftool
//                    truth / render --eye --look --up take it); up is unit
//                    length and perpendicular to target - eye
//   fov_deg          full vertical field of view, degrees
//   width, height    image size in pixels
//   policy           --policy: "view", "breadth-first" or "whole-file"
//   image            only when the frame was written: its file name, relative
//                    to --out (frame_%06d.png, or level_<k>.png)
// A background-only frame (--policy whole-file before the stream is complete)
// has path "background", level -1 and units 0.
#pragma once

#include <array>
#include <cstdio>
#include <string>
#include <utility>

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
  double update_ms = 0;
  bool decoding = false;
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
  std::array<double, 3> eye{}, target{}, up{};
  double fov_deg = 0;
  int width = 0, height = 0;
  std::string policy;
  std::string image;  // empty: no file written for this frame

  nlohmann::json ToJson() const;
};

// A JSON-lines file written line by line, each line flushed at once, so a
// killed writer leaves whole lines only (at most the last one lost).
class JsonLinesWriter {
 public:
  // `what` names the file in errors ("JSON log", "camera record").
  explicit JsonLinesWriter(std::string what) : what_(std::move(what)) {}
  ~JsonLinesWriter();
  JsonLinesWriter(const JsonLinesWriter&) = delete;
  JsonLinesWriter& operator=(const JsonLinesWriter&) = delete;

  // Creates or truncates `path`. IOError naming the path on failure.
  Status Open(const std::string& path);
  bool is_open() const { return file_ != nullptr; }
  Status WriteLine(const nlohmann::json& j);
  Status Close();

 private:
  std::string what_;
  std::FILE* file_ = nullptr;
  std::string path_;
};

class FrameLog : public JsonLinesWriter {
 public:
  FrameLog() : JsonLinesWriter("JSON log") {}
  Status Write(const FrameRecord& r) { return WriteLine(r.ToJson()); }
};

}  // namespace lf::view
