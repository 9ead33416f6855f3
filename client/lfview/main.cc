// lfview: the remote light-field viewer. See viewer.h and --help.
#include <malloc.h>

#include <cstdio>
#include <exception>
#include <string>

#include "client/lfview/viewer.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "common/util/log.h"

namespace {
// Help text over several lines: continuation lines under the first one.
std::string Indent(std::string help) {
  for (size_t i = help.find('\n'); i != std::string::npos; i = help.find('\n', i + 1)) help.insert(i + 1, 30, ' ');
  return help;
}
}  // namespace

int main(int argc, char** argv) {
  // Frames allocate images whose size follows the chosen depth. Keep freed
  // blocks in the heap instead of returning them to the kernel, so a size that
  // changes every frame does not cost fresh page faults every frame (they
  // showed up as frame-time spikes the controller chased).
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  try {
    lf::view::ViewerOptions o;
    std::string log_level = "warn";
    lf::Flags f("lfview",
                "Streams a light-field model from lfserve and shows it while it sharpens, at a steady frame\n"
                "rate: in a GLFW/OpenGL window (mouse: left drag orbit, right drag or shift+left pan, wheel\n"
                "zoom; keys: M/N next/previous model, K kernel, D depth correction, +/- target fps, R reset\n"
                "view, Esc/Q quit), or with --headless through EGL (no display needed) or the CPU\n"
                "renderers, writing frames and one JSON log line per frame.");
    f.Add("--headless", &o.headless, "no window: EGL surfaceless OpenGL, else the CPU renderers");
    lf::AddConnectFlags(&f, &o.connect, &o.access_token, &o.tls, &o.tls_ca_file);
    f.Add("--model", &o.model, "catalog name of the model (window: default the first)");
    f.Add("--frames", &o.frames,
          "frames to render, then exit (headless default 60, unlimited with --duration-ms; window: until closed)");
    f.Add("--out", &o.out_dir, "directory for frames (PNG; EXR with --exr); created if missing");
    f.Add("--json-log", &o.json_log,
          Indent("JSON lines log, one line per frame; t_ms counts from the moment lfview starts connecting (the\n"
                 "handshake included); each line has the frame's camera (eye, target, up, fov_deg, width, height),\n"
                 "policy, and image when the frame was written (keys: client/lfview/frame_log.h, docs/viewer.md)"));
    f.Add("--exr", &o.exr, "write frames as OpenEXR (linear half floats) instead of PNG");
    f.Add("--save-every", &o.save_every, "write every k-th frame as frame_%06d (the last one always)");
    f.Add("--save-frames", &o.save_frames,
          Indent("write every logged frame to --out as frame_%06d.png (name in the log's image key): the frame as\n"
                 "rendered, without the window's overlay"));
    f.Add("--save-on-level", &o.save_on_level, "also write a frame (level_<k>.png) when a level completes");
    f.Add("--save-overlay", &o.save_overlay, "window: write the frame as shown, overlay included");
    f.AddChoice("--camera-path", &o.camera_path, {"fixed", "orbit"}, "camera motion over the frames");
    f.Add("--camera-trace", &o.camera_trace,
          Indent("replay a camera trace: JSON lines {t_ms, eye, target, up, fov_deg}, t_ms ascending on the log's\n"
                 "clock, interpolated in time (holds the first/last pose outside); window: mouse camera ignored"));
    f.Add("--record-camera", &o.record_camera,
          "write the camera as a trace (same format): a line per frame in which it changed, flushed per line");
    f.Add("--duration-ms", &o.duration_ms,
          Indent("run until t_ms reaches N (with --frames: whichever comes first); implies --realtime; headless\n"
                 "with --camera-trace and neither limit: the trace's duration"));
    f.Add("--realtime", &o.realtime,
          "headless: pace frames at --target-fps, as the window does (implied by --duration-ms, --camera-trace)");
    f.AddChoice("--policy", &o.policy, {"view", "breadth-first", "whole-file"},
                Indent("what the server is told: view = the camera in Subscribe.view, then a ViewUpdate when it\n"
                       "moves (at most one per 50 ms); breadth-first = no view (file order); whole-file = no view\n"
                       "and only the background is shown until the whole stream has arrived"));
    f.Add("--target-fps", &o.target_fps, "frame rate the controller aims at (and frames are paced at)");
    f.Add("--simulate-cost", &o.simulate_cost,
          "multiply each frame's drawing time: FACTOR or a schedule FACTOR,FACTOR@FRAME,... (>= 1)");
    f.Add("--simulate-bandwidth", &o.simulate_bandwidth,
          "use received chunks only as fast as a link of this many bytes/s would bring them, in file order "
          "(a chunk not yet received hides the later ones; 0: off)");
    f.Add("--kernel", &o.kernel,
          "2SP: constant, linear; SPP: constant, linear-small, linear-large; auto: the controller picks the "
          "kernel and depth correction with the depth");
    f.Add("--depth-correction", &o.depth_correction, "SPP: depth correction (models with depth maps)");
    f.Add("--depth", &o.fixed_depth, "draw this depth instead of letting the controller choose (>= 0)");
    f.AddChoice("--renderer", &o.renderer, {"auto", "gl", "cpu"}, "headless: auto = EGL if it works, else CPU");
    lf::AddImageSizeFlags(&f, &o.width, &o.height);
    f.Add("--yaw", &o.yaw, "initial camera yaw, degrees (0 = from +z)");
    f.Add("--pitch", &o.pitch, "initial camera elevation, degrees");
    f.Add("--distance", &o.distance, "initial eye distance from the centre, unit-sphere radii (> 1.25)");
    f.Add("--fov", &o.fov, "vertical field of view, degrees");
    lf::AddWorkerThreadsFlag(&f, &o.threads, "the CPU renderers");
    f.AddChoice("--clock", &o.clock, {"wall", "cpu"},
                "frame_ms measure: wall time, or this thread's CPU time (shared machines; CPU renderers "
                "with --threads 1)");
    f.Add("--reconnect-attempts", &o.reconnect_attempts, "consecutive failed reconnects before giving up");
    f.Add("--until-complete", &o.until_complete, "headless: render past --frames until the stream is complete");
    f.Add("--timeout-ms", &o.timeout_ms,
          "headless: give up after this long (past --duration-ms); both: wait this long for level 0");
    f.Add("--debug-drop-after-chunks", &o.debug_drop_after_chunks,
          "testing: cut the connection after this many chunks on each connection (the client resumes)");
    f.Add("--hidden", &o.hidden_window, "window mode with an invisible window (tests)");
    f.Add("--quiet", &o.quiet, "no summary on stdout");
    f.Add("--sync-decode", &o.sync_decode,
          "testing and measurement: decode received chunks on the render thread (no frames while it "
          "decodes) instead of the background worker; the same final model and frame");
    f.Add("--log-level", &log_level, "debug, info, warn, error, off (stderr)");
    if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
    lf::log::Level lvl;
    if (!lf::log::ParseLevel(log_level, &lvl)) {
      std::fprintf(stderr, "lfview: --log-level: unknown level '%s'\n", log_level.c_str());
      return 2;
    }
    lf::log::SetLevel(lvl);
    return lf::view::RunViewer(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lfview: internal error: %s\n", e.what());
    return 1;
  }
}
