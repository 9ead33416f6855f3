// lfview's application: connect to lfserve, stream one model, and draw it
// frame after frame with the frame-rate controller choosing the depth, in a
// GLFW window or headless (EGL, or the CPU renderers as a fallback), writing
// frames and a JSON log (frame_log.h) on request.
#pragma once

#include <cstdint>
#include <string>

namespace lf::view {

struct ViewerOptions {
  bool headless = false;
  std::string connect = "127.0.0.1:7878";
  std::string model;                 // catalog name; empty in a window: the first
  std::string access_token;
  bool tls = false;
  std::string tls_ca_file;
  int64_t frames = -1;               // < 0: headless 60, window until closed
  std::string out_dir;               // frames written here when set
  std::string json_log;
  bool exr = false;
  int64_t save_every = 1;            // write every k-th frame (the last always)
  bool save_on_level = false;        // also write a frame when levels_complete grows
  bool save_overlay = false;         // window: write what is shown, overlay included
  std::string camera_path = "fixed";
  double target_fps = 30;
  std::string simulate_cost = "1";
  double simulate_bandwidth = 0;     // bytes/s; 0 = off
  std::string kernel = "constant";
  bool depth_correction = false;
  double fixed_depth = -1;           // >= 0: no controller, draw this depth
  std::string renderer = "auto";     // auto, gl, cpu
  int width = 640, height = 480;
  double yaw = 30, pitch = 20, distance = 3.0, fov = 40;
  int threads = 0;
  std::string clock = "wall";        // frame_ms measure: wall, or cpu (this thread's CPU time)
  int reconnect_attempts = 10;
  bool until_complete = false;       // headless: keep going until the stream is complete
  int64_t timeout_ms = 60000;        // headless: whole run; both: waiting for level 0
  int64_t debug_drop_after_chunks = 0;
  bool hidden_window = false;
  bool quiet = false;
  bool sync_decode = false;          // tests: decode on the render thread (model_view.h)
  // Evaluation (docs/viewer.md): camera traces, real-time sessions, baselines.
  std::string camera_trace;          // replay this trace (camera_trace.h)
  std::string record_camera;         // record the camera to this trace file
  int64_t duration_ms = 0;           // > 0: run until t_ms reaches this
  bool realtime = false;             // headless: pace frames at target_fps
  bool save_frames = false;          // write every logged frame to out_dir
  std::string policy = "view";       // view, breadth-first, whole-file (view_policy.h)
};

// Runs the viewer; returns the process exit code (0 ok, 1 runtime failure).
int RunViewer(const ViewerOptions& options);

}  // namespace lf::view
