#include "client/lfview/viewer.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include "client/lib/connection.h"
#include "client/lib/stream_client.h"
#include "client/lfview/camera_trace.h"
#include "client/lfview/frame_controller.h"
#include "client/lfview/frame_log.h"
#include "client/lfview/gl_context.h"
#include "client/lfview/gl_util.h"
#include "client/lfview/model_background.h"
#include "client/lfview/model_view.h"
#include "client/lfview/orbit_camera.h"
#include "client/lfview/sim_cost.h"
#include "client/lfview/view_policy.h"
#include "common/render/image_io.h"
#include "common/util/flags.h"
#include "common/util/host_port.h"
#include "common/util/log.h"

namespace lf::view {
namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "lfview: %s\n", message.c_str());
  return 1;
}

struct CatalogInfo {
  std::vector<proto::CatalogEntry> models;
  std::string Names() const {
    std::string s;
    for (const auto& m : models) s += (s.empty() ? "" : ", ") + m.name();
    return s.empty() ? "(empty)" : s;
  }
  const proto::CatalogEntry* Find(const std::string& name) const {
    for (const auto& m : models) if (m.name() == name) return &m;
    return nullptr;
  }
};

StatusOr<CatalogInfo> FetchCatalog(const client::ConnectOptions& copt, const std::string& token) {
  LF_ASSIGN_OR_RETURN(auto conn, client::Connection::Open(copt));
  LF_RETURN_IF_ERROR(conn->Handshake(token, "lfview", 5000).status());
  proto::ClientMessage m;
  m.mutable_catalog_request();
  LF_RETURN_IF_ERROR(conn->Send(m));
  for (int i = 0; i < 16; ++i) {
    LF_ASSIGN_OR_RETURN(auto reply, conn->Receive(5000));
    if (!reply) return Status::Unavailable("no catalog from the server within 5 s");
    if (reply->has_error()) return client::StatusFromError(reply->error());
    if (reply->has_catalog()) {
      CatalogInfo c;
      for (const auto& e : reply->catalog().models()) c.models.push_back(e);
      return c;
    }
  }
  return Status::Unavailable("the server sent no catalog");
}

proto::View ToProtoView(const Camera& c) {
  proto::View v;
  v.mutable_eye()->set_x(c.eye.x);
  v.mutable_eye()->set_y(c.eye.y);
  v.mutable_eye()->set_z(c.eye.z);
  glm::dvec3 d = c.target - c.eye;
  v.mutable_direction()->set_x(d.x);
  v.mutable_direction()->set_y(d.y);
  v.mutable_direction()->set_z(d.z);
  v.set_fov_y_deg(c.fov_y_deg);
  v.set_aspect(static_cast<double>(c.width) / c.height);
  return v;
}

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// One streamed model: its client and view.
struct Stream {
  std::string name;
  std::unique_ptr<client::StreamClient> client;
  std::unique_ptr<ModelView> view;
  std::string failure;       // set once the stream failed
  bool complete = false;
  int connections_seen = 0;
};

// Everything the window's input callbacks change.
struct Input {
  OrbitCamera orbit;
  OrbitCamera home;
  bool dragging = false, panning = false;
  double last_x = 0, last_y = 0;
  int model_step = 0;        // +1 / -1 requested
  bool next_kernel = false, toggle_depth = false;
  double fps_scale = 1.0;
};

void OnMouseButton(GLFWwindow* w, int button, int action, int mods) {
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  bool down = action == GLFW_PRESS;
  if (button == GLFW_MOUSE_BUTTON_LEFT) {
    in->dragging = down && !(mods & GLFW_MOD_SHIFT);
    in->panning = down && (mods & GLFW_MOD_SHIFT);
  } else if (button == GLFW_MOUSE_BUTTON_RIGHT || button == GLFW_MOUSE_BUTTON_MIDDLE) {
    in->panning = down;
  }
  glfwGetCursorPos(w, &in->last_x, &in->last_y);
}

void OnCursor(GLFWwindow* w, double x, double y) {
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  double dx = x - in->last_x, dy = y - in->last_y;
  in->last_x = x;
  in->last_y = y;
  int ww, wh;
  glfwGetWindowSize(w, &ww, &wh);
  if (in->dragging) in->orbit.Orbit(dx, dy);
  if (in->panning) in->orbit.Pan(dx, dy, wh);
}

void OnScroll(GLFWwindow* w, double, double dy) {
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  in->orbit.Zoom(dy);
}

void OnKey(GLFWwindow* w, int key, int, int action, int) {
  if (action != GLFW_PRESS && action != GLFW_REPEAT) return;
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  switch (key) {
    case GLFW_KEY_ESCAPE: case GLFW_KEY_Q: glfwSetWindowShouldClose(w, GLFW_TRUE); break;
    case GLFW_KEY_M: in->model_step = 1; break;
    case GLFW_KEY_N: in->model_step = -1; break;
    case GLFW_KEY_K: in->next_kernel = true; break;
    case GLFW_KEY_D: in->toggle_depth = true; break;
    case GLFW_KEY_EQUAL: case GLFW_KEY_KP_ADD: in->fps_scale *= 1.25; break;
    case GLFW_KEY_MINUS: case GLFW_KEY_KP_SUBTRACT: in->fps_scale /= 1.25; break;
    case GLFW_KEY_R: in->orbit = in->home; break;
    default: break;
  }
}

// What a phase of the frame loop tells the loop: go on to the next phase,
// start the next frame without this one, end the run (summary and exit code
// as usual), or fail at once (the phase has printed why; exit code 1).
enum class Step { kGoOn, kNextFrame, kEnd, kFail };

Step Failed(const std::string& message) {
  Fail(message);
  return Step::kFail;
}

// The frame loop's state from one frame to the next.
struct LoopState {
  int64_t frame = 0;             // frames drawn and logged so far
  int last_saved_level = 0;      // --save-on-level: levels_complete at the last level frame
  double fps_ema = 0;            // the overlay's frame rate
  double last_frame_end = 0;
  double last_draw_ms = 0;       // the previous frame's drawing (bounds this frame's update)
  int exit_code = 0;
  std::optional<FrameRecord> last_record;  // the summary line's
};

// One frame, filled phase by phase (Viewer::RunFrame).
struct FrameState {
  // What has arrived (UpdateModel).
  std::shared_ptr<client::PartialModel> pm;  // null before the stream starts
  uint64_t visible_bytes = 0;    // the chunks under `limit`
  uint32_t limit = 0;            // chunks [0, limit) may be shown
  int levels_complete = 0;
  bool arrived_complete = false; // the stream is complete and every chunk is under `limit`
  double t_update = 0;           // the frame's start (the pacing anchor)
  double update_ms = 0;
  bool decoding = false;
  bool complete = false;         // everything has arrived and is in the drawn model
  // Waiting for level 0 (WaitForLevel0).
  bool waiting_for_level0 = false;
  bool background_only = false;  // draw the model's background, not the model
  // The camera (TakeCamera).
  int width = 0, height = 0;
  double t_ms = 0;
  Camera camera;
  // Drawing (DrawAndMeasure).
  double depth = 0;
  int mode = -1;                 // --kernel auto: the mode drawn
  DrawResult draw;
  Image cpu_image;               // the CPU renderers' frame
  double factor = 1;             // --simulate-cost
  double frame_ms = 0;
  // The record and the end conditions (MakeRecord, IsLastFrame).
  FrameRecord record;
  bool is_last = false;
};

class Viewer {
 public:
  explicit Viewer(const ViewerOptions& o) : o_(o), controller_(o.target_fps), mode_controller_(o.target_fps) {}

  int Run();

 private:
  // Setup, in order (each returns an error message, or "").
  std::string CheckOptions();
  Status OpenOutputs();
  std::string ParseAddress();
  std::string CreateBackend();
  std::string FetchCatalogAndModel(std::string* model);
  void InitInput();
  std::string OpenFirstStream(const std::string& model);
  int SetUp();  // -1 to go on, else the exit code
  // The frame loop: one frame, phase by phase, then the end of the run.
  Step RunFrame();
  Step HandleWindowInput();
  Step UpdateModel(FrameState& f);
  Step WaitForLevel0(FrameState& f);
  Step TakeCamera(FrameState& f);
  Step DrawAndMeasure(FrameState& f);
  void MakeRecord(FrameState& f) const;
  bool IsLastFrame(const FrameState& f) const;
  Step Present(FrameState& f);
  Step EndFrame(const FrameState& f);
  int Finish();
  // Helpers.
  Status OpenStream(const std::string& name, const Camera& camera);
  void FrameSize(int* width, int* height) const;
  Camera CameraAt(double t_ms, int width, int height) const;
  Status RecordCamera(const Camera& camera, double t_ms);
  void SendView(const Camera& camera);
  Status DrawBackground(const client::PartialModel& pm, const Camera& camera, Image* cpu_out, DrawResult* result);
  uint32_t ChunkLimit(const client::PartialModel& pm, uint64_t* visible_bytes) const;
  int LevelsComplete(const client::PartialModel& pm, uint32_t limit) const;
  std::string FramePath(const std::string& stem) const;
  Status SaveImage(const std::string& stem, const Image& img);
  void PollStream();
  std::vector<std::string> OverlayLines(const FrameRecord& r, double fps) const;
  StatusOr<int> ChooseMode(ModelView& view, const Camera& camera, double* depth);

  ViewerOptions o_;
  client::ConnectOptions copt_;
  CatalogInfo catalog_;
  FrameRateController controller_;
  ModeController mode_controller_;   // --kernel auto: depth, kernel and depth correction
  CostSchedule schedule_;
  CameraPath path_ = CameraPath::kFixed;
  std::unique_ptr<GlContext> gl_;
  std::unique_ptr<Stream> stream_;
  double t0_ = 0;
  double stream_t0_ = 0;
  bool gl_ok_ = false;
  bool window_ = false;             // a GLFW window (else headless)
  std::string renderer_;            // the log's: "cpu" or the GL backend's name
  int64_t frames_ = -1;             // frames to draw; < 0: no limit
  StreamPolicy policy_ = StreamPolicy::kView;
  std::optional<CameraTrace> trace_;
  bool realtime_ = false;           // pace frames at the target rate
  double duration_ms_ = 0;          // > 0: the run ends when t_ms reaches it
  double gl_init_ms_ = 0;           // the last OpenStream's ModelView::InitGl
  FrameLog log_;
  JsonLinesWriter camera_record_{"camera record"};
  std::optional<CameraPose> last_recorded_;
  ViewUpdateLimiter view_limiter_;
  std::optional<glm::vec3> background_;  // --policy whole-file, from the header
  Input input_;                     // the window's callbacks change it
  // GL objects (unused without GL); after gl_ and stream_, so released first.
  RenderTarget target_;
  Blitter blitter_;
  TextOverlay overlay_;
  LoopState loop_;
};

Status Viewer::OpenStream(const std::string& name, const Camera& camera) {
  if (stream_) stream_->client->Stop();
  stream_.reset();
  auto s = std::make_unique<Stream>();
  s->name = name;
  const proto::CatalogEntry* e = catalog_.Find(name);
  if (!e) return Status::NotFound("unknown model '" + name + "' (the catalog has: " + catalog_.Names() + ")");
  s->view = e->kind() == proto::MODEL_KIND_SPHERE_PLANE
                ? MakeSppView(o_.threads, o_.sync_decode)
                : MakeTwoSphereView(o_.threads, o_.sync_decode, static_cast<int>(e->max_level()));
  // Progressive policies draw each level before the next is decoded;
  // whole-file decodes everything in one go once it has arrived.
  s->view->set_level_by_level(policy_ != StreamPolicy::kWholeFile);
  Status ks = s->view->SetKernel(o_.kernel == "auto" ? "constant" : o_.kernel);
  if (!ks.ok()) {
    // In a window, a kernel that does not fit the new model's kind falls back.
    if (o_.headless) return ks.WithContext("--kernel");
    LF_RETURN_IF_ERROR(s->view->SetKernel("constant"));
  }
  if (gl_ok_) {
    double t = NowMs();
    LF_RETURN_IF_ERROR(s->view->InitGl());
    gl_init_ms_ = NowMs() - t;
  }
  client::StreamOptions so;
  so.connect = copt_;
  so.access_token = o_.access_token;
  so.client_name = "lfview";
  so.model = name;
  so.reconnect_attempts = std::max(1, o_.reconnect_attempts);
  so.debug_drop_after_chunks = static_cast<uint64_t>(std::max<int64_t>(0, o_.debug_drop_after_chunks));
  if (policy_ == StreamPolicy::kView) {
    so.view = ToProtoView(camera);
    view_limiter_.MarkSent(camera, NowMs());
  }
  background_.reset();
  s->client = std::make_unique<client::StreamClient>(so);
  stream_t0_ = NowMs();
  LF_RETURN_IF_ERROR(s->client->Start().WithContext("subscribing to '" + name + "' at " + o_.connect));
  stream_ = std::move(s);
  controller_.Reset();
  mode_controller_.SetModes({});  // set once the view is ready (depth correction is known then)
  return Status::Ok();
}

uint32_t Viewer::ChunkLimit(const client::PartialModel& pm, uint64_t* visible_bytes) const {
  uint64_t bytes = 0;
  uint32_t limit = pm.chunk_count();
  double budget = o_.simulate_bandwidth > 0 ? o_.simulate_bandwidth * (NowMs() - stream_t0_) / 1000.0 : INFINITY;
  for (uint32_t i = 0; i < pm.chunk_count(); ++i) {
    auto c = pm.chunk(i);
    if (!c) {
      // --simulate-bandwidth shows a prefix of the file: a chunk not yet held
      // hides every later one, so a level is never drawn before the levels above it.
      if (o_.simulate_bandwidth > 0) { limit = i; break; }
      continue;
    }
    if (static_cast<double>(bytes + c->stored.size()) > budget) { limit = i; break; }
    bytes += c->stored.size();
  }
  *visible_bytes = bytes;
  return limit;
}

int Viewer::LevelsComplete(const client::PartialModel& pm, uint32_t limit) const {
  int n = 0;
  for (uint32_t l = 0; l < pm.levels(); ++l) {
    if (pm.level_begin(l + 1) > limit || !pm.level_complete(l)) break;
    ++n;
  }
  return n;
}

std::string Viewer::FramePath(const std::string& stem) const {
  return (std::filesystem::path(o_.out_dir) / (stem + (o_.exr ? ".exr" : ".png"))).string();
}

Status Viewer::SaveImage(const std::string& stem, const Image& img) {
  return WriteImage(FramePath(stem), img);
}

void Viewer::PollStream() {
  if (!stream_ || stream_->complete || !stream_->failure.empty()) return;
  if (stream_->client->stats().connections > std::max(1, stream_->connections_seen)) {
    if (stream_->connections_seen > 0) log::Info("stream_resumed", {{"model", stream_->name}, {"connections", stream_->client->stats().connections}});
  }
  stream_->connections_seen = stream_->client->stats().connections;
  if (!stream_->client->done()) return;
  Status s = stream_->client->Wait(0);
  if (s.ok()) {
    stream_->complete = true;
  } else {
    stream_->failure = s.ToString();
    std::fprintf(stderr, "lfview: stream of '%s' failed: %s (showing what arrived)\n", stream_->name.c_str(),
                 stream_->failure.c_str());
  }
}

std::vector<std::string> Viewer::OverlayLines(const FrameRecord& r, double fps) const {
  std::vector<std::string> l;
  int levels = 0;
  if (stream_ && stream_->client->model()) levels = static_cast<int>(stream_->client->model()->levels());
  l.push_back(r.model + " (" + r.kind + ")  levels " + std::to_string(r.levels_complete) + "/" +
              std::to_string(levels) + (r.complete ? " complete" : ""));
  l.push_back("received " + Fixed(r.bytes_received / 1024.0, 1) + " KiB");
  l.push_back("fps " + Fixed(fps, 1) + "  target " + Fixed(1000.0 / r.target_ms, 1) + "  frame " +
              Fixed(r.frame_ms, 1) + " ms");
  l.push_back("depth " + Fixed(r.depth, 2) + "  level " + std::to_string(r.level) + "  kernel " + r.kernel +
              (r.depth_correction ? "  depth-corr" : ""));
  if (stream_ && !stream_->failure.empty()) l.push_back("stream failed - showing what arrived");
  l.push_back("drag orbit, shift/right pan, wheel zoom");
  l.push_back("M/N model K kernel D depth-corr +/- fps R home Q quit");
  return l;
}

// --kernel auto: the mode controller picks kernel, depth correction and depth
// (a --depth given fixes the depth); the view is set to the chosen mode.
StatusOr<int> Viewer::ChooseMode(ModelView& view, const Camera& camera, double* depth) {
  std::vector<DrawMode> modes = MakeDrawModes(view.kernels(), view.supports_depth_correction());
  if (modes.size() != mode_controller_.modes().size()) mode_controller_.SetModes(modes);
  const auto& ms = mode_controller_.modes();
  double q_min = o_.fixed_depth >= 0 ? *depth : 0.0, q_max = o_.fixed_depth >= 0 ? *depth : view.max_depth();
  ModeController::Choice c = mode_controller_.Choose(q_min, q_max, [&](int m, double q) {
    return view.UnitsFor(q, camera, ms[m].kernel, ms[m].depth_correct);
  });
  LF_RETURN_IF_ERROR(view.SetKernel(ms[c.mode].kernel));
  view.set_depth_correction(ms[c.mode].depth_correct);
  *depth = c.depth;
  return c.mode;
}

std::string Viewer::CheckOptions() {
  auto sched = CostSchedule::Parse(o_.simulate_cost);
  if (!sched.ok()) return sched.status().message();
  schedule_ = *sched;
  auto path = ParseCameraPath(o_.camera_path);
  if (!path.ok()) return path.status().message();
  path_ = *path;
  auto policy = ParseStreamPolicy(o_.policy);
  if (!policy.ok()) return policy.status().message();
  policy_ = *policy;
  if (!(o_.target_fps > 0) || !std::isfinite(o_.target_fps) || o_.target_fps > 10000) {
    return "--target-fps must be in (0, 10000]";
  }
  if (o_.width < 16 || o_.height < 16 || o_.width > 8192 || o_.height > 8192) {
    return "--width and --height must be in [16, 8192]";
  }
  if (!(o_.distance > 1.0) || !std::isfinite(o_.distance)) return "--distance must be > 1 (outside the unit sphere)";
  if (o_.simulate_bandwidth < 0 || !std::isfinite(o_.simulate_bandwidth)) return "--simulate-bandwidth must be >= 0";
  if (o_.save_every < 1) return "--save-every must be >= 1";
  if (o_.timeout_ms < 1) return "--timeout-ms must be >= 1";
  if (o_.duration_ms < 0) return "--duration-ms must be >= 0";
  if (o_.headless && o_.frames == 0) return "--frames must be >= 1";
  if (o_.headless && o_.model.empty()) return "--model is required with --headless";
  if (o_.save_frames && o_.out_dir.empty()) return "--save-frames needs --out DIR";
  if (!o_.camera_trace.empty()) {
    auto t = CameraTrace::Load(o_.camera_trace);
    if (!t.ok()) return "--camera-trace: " + t.status().message();
    trace_ = std::move(*t);
  }
  duration_ms_ = static_cast<double>(o_.duration_ms);
  // Headless with a trace and no other limit: the session lasts as long as the trace.
  if (o_.headless && trace_ && o_.duration_ms == 0 && o_.frames < 0) duration_ms_ = std::max(1.0, trace_->duration_ms());
  realtime_ = o_.realtime || duration_ms_ > 0 || trace_.has_value();
  return "";
}

Status Viewer::OpenOutputs() {
  if (!o_.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o_.out_dir, ec);
    if (ec) return Status::IOError("--out: cannot create directory '" + o_.out_dir + "': " + ec.message());
  }
  if (!o_.json_log.empty()) LF_RETURN_IF_ERROR(log_.Open(o_.json_log));
  if (!o_.record_camera.empty()) LF_RETURN_IF_ERROR(camera_record_.Open(o_.record_camera));
  return Status::Ok();
}

// Headless: EGL surfaceless, else (unless --renderer gl) the CPU renderers;
// window: GLFW; then the GL objects the loop draws with. Returns an error
// message, or "".
std::string Viewer::CreateBackend() {
  renderer_ = "cpu";
  if (o_.headless) {
    if (o_.renderer == "cpu") return "";
    auto ctx = GlContext::CreateHeadless();
    if (!ctx.ok()) {
      if (o_.renderer == "gl") return "--renderer gl: " + ctx.status().message();
      std::fprintf(stderr, "lfview: no OpenGL (%s); using the CPU renderers\n", ctx.status().message().c_str());
      return "";
    }
    gl_ = std::move(*ctx);
  } else {
    auto ctx = GlContext::CreateWindow(o_.width, o_.height, "lfview - " + (o_.model.empty() ? o_.connect : o_.model),
                                       !o_.hidden_window);
    if (!ctx.ok()) return ctx.status().message();
    gl_ = std::move(*ctx);
  }
  gl_ok_ = true;
  window_ = gl_->window() != nullptr;
  renderer_ = gl_->backend_name();
  log::Info("renderer", {{"renderer", renderer_}, {"gl", gl_->Describe()}});
  Status s = blitter_.Init();
  if (s.ok()) s = overlay_.Init();
  return s.ok() ? "" : s.ToString();
}

// The camera of the frame taken at t_ms: the trace's pose, else the window's
// orbit camera, else --camera-path. Its up is made unit and perpendicular to
// the view direction, so the log's camera is the one drawn.
Camera Viewer::CameraAt(double t_ms, int width, int height) const {
  Camera c;
  if (trace_) {
    c = trace_->At(t_ms).ToCamera(width, height);
  } else {
    OrbitCamera orbit =
        window_ ? input_.orbit : CameraOnPath(path_, input_.orbit, loop_.frame, std::max<int64_t>(frames_, 1));
    c = orbit.ToCamera(width, height);
  }
  c.up = OrthonormalUp(c.eye, c.target, c.up, c.up);
  return c;
}

Status Viewer::RecordCamera(const Camera& camera, double t_ms) {
  if (!camera_record_.is_open()) return Status::Ok();
  CameraPose p = CameraPose::FromCamera(camera, t_ms);
  if (last_recorded_ && last_recorded_->eye == p.eye && last_recorded_->target == p.target &&
      last_recorded_->up == p.up && last_recorded_->fov_deg == p.fov_deg) {
    return Status::Ok();
  }
  // Strictly ascending times, as the parser requires (a frame's t_ms is
  // rounded to 0.01 ms in the log; the record keeps full precision).
  if (last_recorded_ && !(p.t_ms > last_recorded_->t_ms)) return Status::Ok();
  last_recorded_ = p;
  return camera_record_.WriteLine(p.ToJson());
}

void Viewer::SendView(const Camera& camera) {
  if (policy_ != StreamPolicy::kView) return;
  if (view_limiter_.ShouldSend(camera, NowMs())) stream_->client->SetView(ToProtoView(camera));
}

// --policy whole-file before the stream is complete: the model's background
// only, drawn like a model frame (into the target with GL, else an image).
Status Viewer::DrawBackground(const client::PartialModel& pm, const Camera& camera, Image* cpu_out,
                              DrawResult* result) {
  if (!background_) {
    LF_ASSIGN_OR_RETURN(glm::vec3 bg, ModelBackgroundLinear(pm.header()));
    background_ = bg;
  }
  const glm::vec3 bg = *background_;
  if (gl_ok_) {
    glClearColor(bg.r, bg.g, bg.b, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  } else {
    *cpu_out = Image(camera.width, camera.height);
    for (size_t i = 0; i < cpu_out->pixel_count(); ++i) {
      cpu_out->rgb[3 * i] = bg.r;
      cpu_out->rgb[3 * i + 1] = bg.g;
      cpu_out->rgb[3 * i + 2] = bg.b;
    }
  }
  result->units = 0;
  result->level = -1;
  result->path = "background";
  return Status::Ok();
}

// The server's address, from --connect.
std::string Viewer::ParseAddress() {
  uint16_t port = 0;
  if (!SplitHostPort(o_.connect, &copt_.host, &port).ok() || port == 0) {
    return "--connect: expected HOST:PORT, got '" + o_.connect + "'";
  }
  copt_.port = port;
  copt_.tls = o_.tls;
  copt_.tls_ca_file = o_.tls_ca_file;
  return "";
}

// t_ms = 0: lfview starts connecting (the catalog request, then the stream).
// `model` is --model, else the catalog's first.
std::string Viewer::FetchCatalogAndModel(std::string* model) {
  t0_ = NowMs();
  auto cat = FetchCatalog(copt_, o_.access_token);
  if (!cat.ok()) return "cannot reach lfserve at " + o_.connect + ": " + cat.status().ToString();
  catalog_ = *cat;
  *model = o_.model;
  if (model->empty()) {
    if (catalog_.models.empty()) return "the server at " + o_.connect + " serves no models";
    *model = catalog_.models.front().name();
  }
  if (!catalog_.Find(*model)) {
    return "unknown model '" + *model + "' (the catalog at " + o_.connect + " has: " + catalog_.Names() + ")";
  }
  if (window_) gl_->SetTitle("lfview - " + *model);
  return "";
}

// The orbit camera from the flags; a window's callbacks change it.
void Viewer::InitInput() {
  input_.orbit.yaw_deg = o_.yaw;
  input_.orbit.pitch_deg = o_.pitch;
  input_.orbit.distance = o_.distance;
  input_.orbit.fov_y_deg = o_.fov;
  input_.orbit.Normalize();
  input_.home = input_.orbit;
  if (!window_) return;
  GLFWwindow* w = gl_->window();
  glfwSetWindowUserPointer(w, &input_);
  glfwSetMouseButtonCallback(w, OnMouseButton);
  glfwSetCursorPosCallback(w, OnCursor);
  glfwSetScrollCallback(w, OnScroll);
  glfwSetKeyCallback(w, OnKey);
}

std::string Viewer::OpenFirstStream(const std::string& model) {
  int fw, fh;
  FrameSize(&fw, &fh);
  Status os = OpenStream(model, CameraAt(0, std::max(fw, 16), std::max(fh, 16)));
  if (!os.ok()) return os.message();
  // The view's GL setup (shaders, buffers) runs before its stream connects
  // and is the viewer's start-up, not the network's: it is not counted.
  t0_ += gl_init_ms_;
  return "";
}

int Viewer::SetUp() {
  if (std::string e = CheckOptions(); !e.empty()) return Fail(e);
  // --frames: headless default 60 unless --duration-ms bounds the run; < 0 = no limit.
  frames_ = o_.frames >= 0 ? o_.frames : (o_.headless && duration_ms_ == 0 ? 60 : -1);
  if (Status s = OpenOutputs(); !s.ok()) return Fail(s.message());
  if (std::string e = ParseAddress(); !e.empty()) return Fail(e);
  // The rendering backend first, so that t_ms counts the network only.
  if (std::string e = CreateBackend(); !e.empty()) return Fail(e);
  std::string model;
  if (std::string e = FetchCatalogAndModel(&model); !e.empty()) return Fail(e);
  InitInput();
  if (std::string e = OpenFirstStream(model); !e.empty()) return Fail(e);
  loop_.last_frame_end = NowMs();
  return -1;
}

int Viewer::Run() {
  if (int rc = SetUp(); rc >= 0) return rc;
  for (;;) {
    Step step = RunFrame();
    if (step == Step::kFail) return 1;
    if (step == Step::kEnd) break;
  }
  return Finish();
}

Step Viewer::RunFrame() {
  if (window_) {
    if (Step s = HandleWindowInput(); s != Step::kGoOn) return s;
  }
  PollStream();
  FrameState f;
  Step s = UpdateModel(f);
  if (s == Step::kGoOn) s = WaitForLevel0(f);
  if (s == Step::kGoOn) s = TakeCamera(f);
  if (s == Step::kGoOn) s = DrawAndMeasure(f);
  if (s != Step::kGoOn) return s;
  MakeRecord(f);
  f.is_last = IsLastFrame(f);
  s = Present(f);
  return s == Step::kGoOn ? EndFrame(f) : s;
}

void Viewer::FrameSize(int* width, int* height) const {
  *width = o_.width;
  *height = o_.height;
  if (window_) gl_->FramebufferSize(width, height);
}

// The window's events: close, M/N another model, K the next kernel, D depth
// correction, +/- the target rate (the camera is moved by the callbacks).
Step Viewer::HandleWindowInput() {
  gl_->PollEvents();
  if (gl_->ShouldClose()) {
    if (stream_ && !stream_->complete) std::fprintf(stderr, "lfview: window closed while streaming; stopping\n");
    return Step::kEnd;
  }
  if (input_.model_step != 0 && !catalog_.models.empty()) {
    int n = static_cast<int>(catalog_.models.size());
    int cur = 0;
    for (int i = 0; i < n; ++i) if (catalog_.models[i].name() == stream_->name) cur = i;
    std::string next = catalog_.models[((cur + input_.model_step) % n + n) % n].name();
    input_.model_step = 0;
    int fw, fh;
    FrameSize(&fw, &fh);
    Status s = OpenStream(next, CameraAt(NowMs() - t0_, std::max(fw, 16), std::max(fh, 16)));
    if (!s.ok()) return Failed(s.ToString());
    gl_->SetTitle("lfview - " + next);
  }
  if (input_.next_kernel) {
    input_.next_kernel = false;
    auto ks = stream_->view->kernels();
    auto it = std::find(ks.begin(), ks.end(), stream_->view->kernel());
    size_t i = it == ks.end() ? 0 : (it - ks.begin() + 1) % ks.size();
    if (Status s = stream_->view->SetKernel(ks[i]); !s.ok()) {
      std::fprintf(stderr, "lfview: kernel '%s': %s\n", ks[i].c_str(), s.ToString().c_str());
    }
  }
  if (input_.toggle_depth) {
    input_.toggle_depth = false;
    stream_->view->set_depth_correction(!stream_->view->depth_correction());
  }
  if (input_.fps_scale != 1.0) {
    controller_.set_target_fps(std::clamp(controller_.target_fps() * input_.fps_scale, 1.0, 1000.0));
    mode_controller_.set_target_fps(controller_.target_fps());
    input_.fps_scale = 1.0;
  }
  return Step::kGoOn;
}

// What has arrived, and the view updated with it (decoding runs on the view's
// worker; the frame shows what is decoded).
Step Viewer::UpdateModel(FrameState& f) {
  f.pm = stream_->client->model();
  if (f.pm) {
    f.limit = ChunkLimit(*f.pm, &f.visible_bytes);
    f.levels_complete = LevelsComplete(*f.pm, f.limit);
  }
  f.arrived_complete = stream_->complete && f.pm && f.limit >= f.pm->chunk_count();
  f.t_update = NowMs();
  if (f.pm && (policy_ != StreamPolicy::kWholeFile || f.arrived_complete)) {
    bool done_visible = (stream_->complete || !stream_->failure.empty()) && f.limit >= f.pm->chunk_count();
    stream_->view->set_update_budget_ms(std::max(2.0, controller_.target_ms() - loop_.last_draw_ms - 2.0));
    auto changed = stream_->view->Update(*f.pm, f.limit, done_visible);
    if (!changed.ok()) return Failed("model '" + stream_->name + "': " + changed.status().ToString());
    if (o_.depth_correction && !stream_->view->depth_correction() && stream_->view->supports_depth_correction()) {
      stream_->view->set_depth_correction(true);
    }
  }
  f.update_ms = NowMs() - f.t_update;
  f.decoding = f.pm && stream_->view->decoding();
  f.complete = f.arrived_complete && !f.decoding;
  return Step::kGoOn;
}

// --policy whole-file: nothing of the model until all of it is here (and
// decoded). Every policy: the model's background (from its header) until
// level 0 is drawable, so all policies show the same while they wait.
// (Paced runs only: the window and --realtime show a frame every target_ms;
// an unpaced headless run's --frames are frames of the model.) Nothing
// drawable yet: wait (a window stays responsive) until --timeout-ms.
Step Viewer::WaitForLevel0(FrameState& f) {
  const bool not_ready = f.pm && policy_ != StreamPolicy::kWholeFile && !stream_->view->ready();
  f.waiting_for_level0 = not_ready && (window_ || realtime_);
  f.background_only = f.pm && ((policy_ == StreamPolicy::kWholeFile && !f.complete) || f.waiting_for_level0);
  if (!f.pm || not_ready) {
    if (!stream_->failure.empty()) return Failed("no data for '" + stream_->name + "': " + stream_->failure);
    if (NowMs() - stream_t0_ > static_cast<double>(o_.timeout_ms)) {
      return Failed("no data: level 0 of '" + stream_->name + "' did not arrive within " +
                    std::to_string(o_.timeout_ms) + " ms");
    }
  }
  if (f.pm && !(not_ready && !f.waiting_for_level0)) return Step::kGoOn;
  if (window_) {
    int fw, fh;
    gl_->FramebufferSize(&fw, &fh);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, fw, fh);
    glClearColor(0.05f, 0.05f, 0.08f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    overlay_.Draw({"connecting to " + o_.connect + " / waiting for '" + stream_->name + "' level 0"}, fw, fh);
    gl_->SwapBuffers();
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  return Step::kNextFrame;
}

// The camera, taken at the frame's t_ms, sent to the server and recorded.
Step Viewer::TakeCamera(FrameState& f) {
  FrameSize(&f.width, &f.height);
  if (f.width < 16 || f.height < 16) {  // minimised
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return Step::kNextFrame;
  }
  // The frame's time is its start (the pacing anchor, before the update), so
  // paced frames are logged target_ms apart whatever each update took.
  f.t_ms = f.t_update - t0_;
  if (duration_ms_ > 0 && f.t_ms >= duration_ms_ &&
      (!o_.headless || !o_.until_complete || f.complete || !stream_->failure.empty())) {
    return Step::kEnd;  // --duration-ms reached (a late frame; the last is normally predicted by IsLastFrame)
  }
  f.camera = CameraAt(f.t_ms, f.width, f.height);
  SendView(f.camera);
  stream_->view->set_decode_eye(f.camera.eye);
  if (Status s = RecordCamera(f.camera, f.t_ms); !s.ok()) return Failed(s.ToString());
  return Step::kGoOn;
}

// Choose the depth (and with --kernel auto the mode), draw, and measure the
// drawing (--simulate-cost stretches it) for the controller.
Step Viewer::DrawAndMeasure(FrameState& f) {
  ModelView& view = *stream_->view;
  if (!f.background_only) {
    f.depth = o_.fixed_depth >= 0 ? std::min(o_.fixed_depth, view.max_depth())
                                  : controller_.Choose(0.0, view.max_depth(),
                                                       [&](double q) { return view.Units(q, f.camera); });
    if (o_.kernel == "auto") {
      StatusOr<int> mode = ChooseMode(view, f.camera, &f.depth);
      if (!mode.ok()) return Failed(mode.status().ToString());
      f.mode = *mode;
    }
  }
  if (gl_ok_) {
    if (Status s = target_.Resize(f.width, f.height); !s.ok()) return Failed(s.ToString());
    target_.Bind();
  }
  const bool cpu_clock = o_.clock == "cpu";
  double t_draw = NowMs();
  double c_draw = cpu_clock ? ThreadCpuMs() : 0.0;
  Status ds = f.background_only ? DrawBackground(*f.pm, f.camera, &f.cpu_image, &f.draw)
                                : view.Draw(f.depth, f.camera, gl_ok_, &target_, &f.cpu_image, &f.draw);
  if (!ds.ok()) return Failed("drawing '" + stream_->name + "': " + ds.ToString());
  if (gl_ok_) glFinish();
  loop_.last_draw_ms = NowMs() - t_draw;
  f.factor = schedule_.FactorAt(loop_.frame);
  if (cpu_clock) {
    double real_ms = ThreadCpuMs() - c_draw;
    if (f.factor > 1.0) BusyWaitCpuUntil(c_draw, f.factor * real_ms);
    f.frame_ms = ThreadCpuMs() - c_draw;
  } else {
    double real_ms = NowMs() - t_draw;
    if (f.factor > 1.0) BusyWaitUntil(t_draw, f.factor * real_ms);
    f.frame_ms = NowMs() - t_draw;
  }
  if (f.mode >= 0) {
    mode_controller_.Observe(f.mode, f.draw.units, f.frame_ms);
  } else {
    controller_.Observe(f.draw.units, f.frame_ms);
  }
  return Step::kGoOn;
}

// The frame's log record (its image is named by Present).
void Viewer::MakeRecord(FrameState& f) const {
  const ModelView& view = *stream_->view;
  FrameRecord& r = f.record;
  r.frame = loop_.frame;
  r.t_ms = f.t_ms;
  r.levels_complete = f.levels_complete;
  r.bytes_received = o_.simulate_bandwidth > 0 ? f.visible_bytes : stream_->client->stats().bytes_received;
  r.depth = f.depth;
  r.level = f.draw.level;
  r.kernel = view.kernel();
  r.frame_ms = f.frame_ms;
  r.update_ms = f.update_ms;
  r.decoding = f.decoding;
  r.target_ms = controller_.target_ms();
  r.units = f.draw.units;
  r.ms_per_unit = f.mode >= 0 ? mode_controller_.ms_per_unit(f.mode) : controller_.ms_per_unit();
  r.sim_factor = f.factor;
  r.renderer = renderer_;
  r.path = f.draw.path;
  r.kind = view.kind_name();
  r.model = stream_->name;
  r.depth_correction = view.depth_correction();
  r.complete = f.complete;
  r.eye = {f.camera.eye.x, f.camera.eye.y, f.camera.eye.z};
  r.target = {f.camera.target.x, f.camera.target.y, f.camera.target.z};
  r.up = {f.camera.up.x, f.camera.up.y, f.camera.up.z};
  r.fov_deg = f.camera.fov_y_deg;
  r.width = f.width;
  r.height = f.height;
  r.policy = StreamPolicyName(policy_);
}

// The last frame: --frames and --duration-ms (whichever comes first; the
// next paced frame would start at or after the duration), and headless
// with --until-complete not before the stream is complete.
bool Viewer::IsLastFrame(const FrameState& f) const {
  bool limit_reached = (frames_ >= 0 && loop_.frame + 1 >= frames_) ||
                       (duration_ms_ > 0 && f.t_ms + controller_.target_ms() >= duration_ms_);
  if (!o_.headless) return limit_reached;
  return limit_reached && (!o_.until_complete || f.complete || !stream_->failure.empty());
}

// Show the frame (window: with the overlay), save it (--out) and log it.
Step Viewer::Present(FrameState& f) {
  FrameRecord& r = f.record;
  bool want_save = !o_.out_dir.empty() && (o_.save_frames || loop_.frame % o_.save_every == 0 || f.is_last);
  // A level's frame once the drawn model has it (the decode worker caught up).
  bool level_save = !o_.out_dir.empty() && o_.save_on_level && f.levels_complete > loop_.last_saved_level &&
                    !f.decoding && !f.waiting_for_level0;
  Image shown;
  if (window_) {
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, f.width, f.height);
    blitter_.Draw(target_.color_texture(), true, false);
    if ((want_save || level_save) && !o_.save_overlay) shown = ReadBackBufferSrgb(f.width, f.height);
    overlay_.Draw(OverlayLines(r, loop_.fps_ema), f.width, f.height);
    if ((want_save || level_save) && o_.save_overlay) shown = ReadBackBufferSrgb(f.width, f.height);
    gl_->SwapBuffers();
  } else if (want_save || level_save) {
    shown = gl_ok_ ? target_.ReadLinear() : std::move(f.cpu_image);
  }
  if (want_save) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "frame_%06lld", static_cast<long long>(loop_.frame));
    if (Status s = SaveImage(stem, shown); !s.ok()) return Failed(s.ToString());
    r.image = std::filesystem::path(FramePath(stem)).filename().string();
  }
  if (level_save) {
    std::string stem = "level_" + std::to_string(f.levels_complete - 1);
    if (Status s = SaveImage(stem, shown); !s.ok()) return Failed(s.ToString());
    loop_.last_saved_level = f.levels_complete;
    if (r.image.empty()) r.image = std::filesystem::path(FramePath(stem)).filename().string();
  }
  if (log_.is_open()) {
    if (Status s = log_.Write(r); !s.ok()) return Failed(s.ToString());
  }
  return Step::kGoOn;
}

// The frame rate, pacing to the target (a frame, its update then its
// drawing, starts every target_ms at most), and the end of the run.
Step Viewer::EndFrame(const FrameState& f) {
  double end = NowMs();
  double interval = end - loop_.last_frame_end;
  loop_.last_frame_end = end;
  if (interval > 0) {
    loop_.fps_ema = loop_.fps_ema == 0 ? 1000.0 / interval : 0.9 * loop_.fps_ema + 0.1 * 1000.0 / interval;
  }
  loop_.last_record = f.record;
  ++loop_.frame;
  if (window_ || realtime_) {
    double spare = controller_.target_ms() - (NowMs() - f.t_update);
    if (spare > 1) std::this_thread::sleep_for(std::chrono::microseconds(static_cast<int64_t>(spare * 1000)));
  }
  if (f.is_last) return Step::kEnd;
  const double run_limit_ms = static_cast<double>(o_.timeout_ms) + duration_ms_;
  if (!window_ && NowMs() - t0_ > run_limit_ms) {
    std::fprintf(stderr, "lfview: timed out after %lld ms (%lld frames; stream %s)\n",
                 static_cast<long long>(run_limit_ms), static_cast<long long>(loop_.frame),
                 stream_->complete ? "complete" : "incomplete");
    loop_.exit_code = 1;
    return Step::kEnd;
  }
  return Step::kGoOn;
}

// The summary line, then streaming stopped and the files closed.
int Viewer::Finish() {
  if (stream_ && !stream_->failure.empty()) loop_.exit_code = 1;
  if (!o_.quiet && loop_.last_record) {
    const FrameRecord& r = *loop_.last_record;
    std::printf("lfview: %s '%s' (%s): %lld frames, levels %d complete%s, %llu bytes, last depth %.2f "
                "kernel %s, frame %.2f ms (target %.2f), renderer %s, policy %s\n",
                r.kind.c_str(), r.model.c_str(), o_.connect.c_str(), static_cast<long long>(loop_.frame),
                r.levels_complete, r.complete ? " (stream complete)" : "", r.bytes_received, r.depth,
                r.kernel.c_str(), r.frame_ms, r.target_ms, r.renderer.c_str(), r.policy.c_str());
  }
  // Stop streaming and release GL objects before the context goes.
  if (stream_) {
    stream_->client->Stop();
    stream_.reset();
  }
  for (JsonLinesWriter* w : {static_cast<JsonLinesWriter*>(&log_), &camera_record_}) {
    Status cs = w->Close();
    if (!cs.ok()) return Fail(cs.ToString());
  }
  return loop_.exit_code;
}

}  // namespace

int RunViewer(const ViewerOptions& options) {
  Viewer v(options);
  return v.Run();
}

}  // namespace lf::view
