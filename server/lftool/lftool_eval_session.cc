// lftool eval-session: what a user sees, frame by frame, while a model streams
// over a shaped link and the camera moves.
//
//   lftool eval-session --model m.lfm --scene spheres --camera-trace tools/eval/traces/X.jsonl
//                       --bandwidth-trace tools/eval/bandwidth/const-25.txt --out /tmp/es --policy all --json
//
// For each policy asked for it: makes a shaped link (shaped_link.h: two network
// namespaces joined by a veth pair under tc tbf following the bandwidth trace;
// without root or netns a paced user-space relay on loopback), runs lfserve on
// one side and headless lfview on the other (--camera-trace, --duration-ms,
// --policy, every frame saved with its camera in the JSON log), then renders
// the ground truth at each compared frame's camera (the same Camera and
// RenderGroundTruth as `lftool truth`, each distinct camera once) and measures
// PSNR and SSIM (common/render/metrics.h). Writes DIR/<policy>/frames.csv,
// DIR/session.json and DIR/session.png (tools/eval/plots/session_plot.py).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/render/image_io.h"
#include "common/render/metrics.h"
#include "common/util/file.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "common/util/progress.h"
#include "server/lftool/commands.h"
#include "server/lftool/session/bandwidth_trace.h"
#include "server/lftool/session/session_quality.h"
#include "server/lftool/session/shaped_link.h"
#include "server/lftool/session/subprocess.h"

namespace lf::tool {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Options {
  std::string model, scene, camera_trace, bandwidth_trace, out, policy = "view", kernel;
  std::string lfserve_bin, lfview_bin, plot_script, viewer_args;
  int width = 320, height = 320;
  int64_t duration_ms = 10000;
  double target_fps = 30;
  int compare_stride = 1, max_frames_compared = 200, supersample = 2, threads = 0;
  bool json = false, keep = false, simulate_bandwidth = false, no_plots = false, quiet = false;
};

const char* const kPolicies[] = {"whole-file", "breadth-first", "view"};

int Fail(const Status& s) {
  std::fprintf(stderr, "lftool eval-session: %s\n", s.message().c_str());
  return 1;
}

const auto g_start = std::chrono::steady_clock::now();

void Say(const Options& o, const std::string& msg) {
  if (o.quiet) return;
  double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - g_start).count();
  std::fprintf(stderr, "eval-session: [%6.1f s] %s\n", s, msg.c_str());
}

std::string Fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// Light check of the camera trace (lfview reads it): JSON lines with t_ms, so a
// wrong file is named before anything starts.
Status CheckCameraTrace(const std::string& path) {
  std::ifstream f(path);
  if (!f) return Status::NotFound("--camera-trace " + path + ": cannot open");
  std::string line;
  int n = 0, lines = 0;
  while (std::getline(f, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[line.find_first_not_of(" \t")] == '#') continue;
    json j;
    try {
      j = json::parse(line);
    } catch (const std::exception& e) {
      return Status::InvalidArgument(path + ":" + std::to_string(n) + ": not JSON: " + e.what());
    }
    if (!j.is_object() || !j.contains("t_ms") || !j["t_ms"].is_number())
      return Status::InvalidArgument(path + ":" + std::to_string(n) + ": expected an object with a number 't_ms'");
    ++lines;
  }
  if (lines == 0) return Status::InvalidArgument("--camera-trace " + path + ": no camera lines");
  return Status::Ok();
}

std::vector<std::string> SplitWords(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  std::string w;
  while (in >> w) out.push_back(w);
  return out;
}

struct Row {
  double t_ms = 0;
  long long frame = 0;
  int levels_complete = 0;
  unsigned long long bytes = 0;
  double mbit = 0;
  bool compared = false, complete = false;
  double psnr = NAN, ssim = NAN;
};

json OptNum(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

struct Context {
  const Options& o;
  const BandwidthTrace& trace;
  std::string lfserve, lfview, models_dir, model_name;
  GroundTruthCache* truth;
};

// The policy's link: the netns link unless --simulate-bandwidth or an earlier
// policy fell back (then, and when it cannot be made, the paced relay).
StatusOr<std::unique_ptr<ShapedLink>> OpenLink(const Context& c, const std::string& dir, bool* fell_back) {
  if (!c.o.simulate_bandwidth && !*fell_back) {
    auto l = MakeNetnsLink(c.trace, dir);
    if (l.ok()) return std::move(*l);
    *fell_back = true;
    std::fprintf(stderr,
                 "eval-session: no shaped network link (%s): falling back to --simulate-bandwidth, a user-space "
                 "relay on loopback paced by the same trace\n",
                 l.status().message().c_str());
  }
  return MakeRelayLink(c.trace);
}

// lfserve on the link's server side, headless lfview on its client side for
// --duration-ms; the viewer's JSON log is dir/log.jsonl.
Status StreamThroughLink(const Context& c, const std::string& policy, const std::string& dir, ShapedLink* link,
                         const std::string& log_path) {
  const Options& o = c.o;
  ServerProcess server;
  std::vector<std::string> sargv = link->ServerPrefix();
  for (const std::string& a : {c.lfserve, std::string("--listen"), link->ServerListenAddress(), std::string("--models"),
                               c.models_dir, std::string("--log-level"), std::string("warn")})
    sargv.push_back(a);
  LF_RETURN_IF_ERROR(server.Start(sargv, dir + "/lfserve.err", "listening on "));
  LF_ASSIGN_OR_RETURN(std::string connect, link->Attach(server.address()));

  std::vector<std::string> vargv = link->ClientPrefix();
  for (const std::string& a :
       {c.lfview, std::string("--headless"), std::string("--connect"), connect, std::string("--model"), c.model_name,
        std::string("--json-log"), log_path, std::string("--out"), dir + "/frames", std::string("--save-frames"),
        std::string("--camera-trace"), o.camera_trace, std::string("--duration-ms"), std::to_string(o.duration_ms),
        std::string("--target-fps"), Fmt("%g", o.target_fps), std::string("--policy"), policy, std::string("--width"),
        std::to_string(o.width), std::string("--height"), std::to_string(o.height), std::string("--quiet")})
    vargv.push_back(a);
  if (!o.kernel.empty()) {
    vargv.push_back("--kernel");
    vargv.push_back(o.kernel);
  }
  for (const auto& w : SplitWords(o.viewer_args)) vargv.push_back(w);

  Say(o, "[" + policy + "] streaming " + c.model_name + " for " + std::to_string(o.duration_ms) + " ms to lfview at " +
             connect);
  link->StartClock();
  LF_ASSIGN_OR_RETURN(ProcResult vr, RunProcess(vargv, dir, "lfview", o.duration_ms / 1000.0 + 120));
  Say(o, "[" + policy + "] lfview exited (" + std::to_string(vr.exit_code) + ") after " + Fmt("%.1f", vr.seconds) + " s");
  server.Stop();
  link->Stop();
  if (vr.timed_out) return Status::Unavailable("lfview did not finish (log " + dir + "/lfview.err)");
  if (vr.exit_code != 0) {
    std::string e = vr.err.substr(0, 800);
    while (!e.empty() && e.back() == '\n') e.pop_back();
    return Status::Internal("lfview failed (exit " + std::to_string(vr.exit_code) + ", log " + dir +
                            "/lfview.err): " + e);
  }
  return Status::Ok();
}

// The compared frames' PSNR / SSIM against the ground truth at their cameras:
// filled into `rows`, and one QualitySample per compared frame.
StatusOr<std::vector<QualitySample>> CompareFrames(const Context& c, const std::string& policy, const std::string& dir,
                                                   const std::string& log_path, const std::vector<LoggedFrame>& frames,
                                                   std::vector<Row>* rows) {
  const Options& o = c.o;
  std::vector<size_t> chosen = ChooseCompared(frames.size(), o.compare_stride, o.max_frames_compared);
  Say(o, "[" + policy + "] " + std::to_string(frames.size()) + " frames in " + Fmt("%.0f", frames.back().t_ms) +
             " ms; comparing " + std::to_string(chosen.size()) + " with the ground truth");
  std::vector<QualitySample> samples;
  Progress progress("compare " + policy, chosen.size(), "frames", o.quiet);
  for (size_t i : chosen) {
    const LoggedFrame& f = frames[i];
    if (f.image.empty())
      return Status::Internal(log_path + ": frame " + std::to_string(f.frame) +
                              " has no 'image' (the viewer saved no frame for it)");
    std::string img_path = dir + "/frames/" + f.image;
    LF_ASSIGN_OR_RETURN(Image shown, ReadImage(img_path));
    const Image& truth = c.truth->Get(f.camera);
    StatusOr<ImageComparison> cmp = CompareImages(shown, truth);
    if (!cmp.ok()) return Status::Internal(img_path + " vs the ground truth at its camera: " + cmp.status().message());
    (*rows)[i].compared = true;
    (*rows)[i].psnr = cmp->psnr_db;
    (*rows)[i].ssim = cmp->ssim;
    samples.push_back({f.t_ms, cmp->ssim});
    progress.Add();
  }
  return samples;
}

Status WriteFramesCsv(const std::string& path, const std::vector<Row>& rows) {
  std::ostringstream csv;
  csv << "t_ms,frame,psnr_db,ssim,levels_complete,bytes_received,mbit,complete\n";
  for (const Row& r : rows) {
    csv << Fmt("%.3f", r.t_ms) << ',' << r.frame << ',' << (r.compared ? Fmt("%.4f", r.psnr) : "") << ','
        << (r.compared ? Fmt("%.5f", r.ssim) : "") << ',' << r.levels_complete << ',' << r.bytes << ','
        << Fmt("%g", r.mbit) << ',' << (r.complete ? 1 : 0) << '\n';
  }
  std::string text = csv.str();
  return WriteFileAtomic(path, {reinterpret_cast<const uint8_t*>(text.data()), text.size()});
}

// The policy's summary object (keys: docs/session-quality.md).
json SummarizePolicy(const Options& o, const std::string& policy, const std::string& dir, const std::string& log_path,
                     const std::string& link_kind, const std::vector<LoggedFrame>& frames,
                     const std::vector<Row>& rows, const std::vector<QualitySample>& samples) {
  double sum_psnr = 0, sum_ssim = 0;
  for (const Row& r : rows)
    if (r.compared) {
      sum_psnr += r.psnr;
      sum_ssim += r.ssim;
    }
  json tts = json::object(), rec = json::object();
  for (double thr : {0.90, 0.95}) {
    std::string k = Fmt("%.2f", thr);
    tts[k] = OptNum(TimeToSustained(samples, thr));
    Recovery r = Recoveries(samples, thr);
    rec[k] = {{"dips", r.dips}, {"max_ms", r.max_ms}, {"unrecovered", r.unrecovered}};
  }
  auto first_complete = std::find_if(frames.begin(), frames.end(), [](const LoggedFrame& f) { return f.complete; });
  double n = static_cast<double>(samples.size());
  return {{"policy", policy},
          {"frames", frames.size()},
          {"frames_compared", samples.size()},
          {"duration_ms", frames.back().t_ms},
          {"mean_psnr_db", sum_psnr / n},
          {"mean_ssim", sum_ssim / n},
          {"mean_ssim_time_weighted", TimeWeightedMean(samples, std::max<double>(frames.back().t_ms, o.duration_ms))},
          {"first_frame_ms", frames.front().t_ms},
          {"time_to_ssim_ms", tts},
          {"recovery_ms", rec},
          {"bytes_received", frames.back().bytes_received},
          {"levels_complete", frames.back().levels_complete},
          {"complete_ms", first_complete == frames.end() ? json(nullptr) : json(first_complete->t_ms)},
          {"link", link_kind},
          {"csv", dir + "/frames.csv"},
          {"log", log_path}};
}

// One session with one policy: stream, log, compare. Returns the summary.
StatusOr<json> RunPolicy(const Context& c, const std::string& policy, bool* fell_back) {
  const Options& o = c.o;
  std::string dir = o.out + "/" + policy;
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir + "/frames", ec);
  if (ec) return Status::IOError(dir + ": cannot create: " + ec.message());

  LF_ASSIGN_OR_RETURN(std::unique_ptr<ShapedLink> link, OpenLink(c, dir, fell_back));
  Say(o, "[" + policy + "] link: " + link->Describe());
  std::string log_path = dir + "/log.jsonl";
  LF_RETURN_IF_ERROR(StreamThroughLink(c, policy, dir, link.get(), log_path));

  LF_ASSIGN_OR_RETURN(std::vector<LoggedFrame> frames, LoadFrameLog(log_path));
  if (frames.empty()) return Status::Internal("lfview logged no frames (" + log_path + ")");
  std::vector<Row> rows(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    const LoggedFrame& f = frames[i];
    rows[i] = Row{f.t_ms, f.frame, f.levels_complete, f.bytes_received, c.trace.MbitAt(f.t_ms), false, f.complete};
  }
  LF_ASSIGN_OR_RETURN(std::vector<QualitySample> samples, CompareFrames(c, policy, dir, log_path, frames, &rows));
  if (!o.keep) fs::remove_all(dir + "/frames", ec);
  LF_RETURN_IF_ERROR(WriteFramesCsv(dir + "/frames.csv", rows));
  return SummarizePolicy(o, policy, dir, log_path, link->kind(), frames, rows, samples);
}

// Parses and checks the flags: -1 to go on, else the exit code.
int ParseOptions(int argc, char** argv, Options* out) {
  Options& o = *out;
  o.plot_script = EvalPlotScript("session_plot.py");
  Flags f("lftool eval-session",
          "Streams a model through a shaped link (network namespaces + tc tbf following a bandwidth\n"
          "trace; without root or netns a paced user-space relay on loopback) to headless lfview\n"
          "following a camera trace, and measures every shown frame against the ground truth at its\n"
          "camera: PSNR / SSIM over time, time to a sustained SSIM, bytes. Writes DIR/<policy>/frames.csv,\n"
          "DIR/session.json and DIR/session.png. --policy all runs whole-file, breadth-first and view\n"
          "one after the other (the JSON then maps each policy to its object).\n"
          "Bandwidth trace: lines 't_ms, mbit' (first at 0). Camera trace: lfview's --camera-trace.");
  f.Add("--model", &o.model, "the model file (.lfm) to stream");
  AddSceneFlag(&f, &o.scene, "the model's scene, the ground truth");
  f.Add("--camera-trace", &o.camera_trace, "camera trace, JSON lines {t_ms, eye, target, up, fov_deg}");
  f.Add("--bandwidth-trace", &o.bandwidth_trace, "bandwidth trace, lines 't_ms, mbit'");
  f.Add("--out", &o.out, "output directory (created)");
  f.AddChoice("--policy", &o.policy, {"view", "breadth-first", "whole-file", "all"},
              "streaming policy of the viewer: view (the product), breadth-first, whole-file, or all three");
  AddImageSizeFlags(&f, &o.width, &o.height);
  f.Add("--duration-ms", &o.duration_ms, "session length from connecting, ms");
  f.Add("--target-fps", &o.target_fps, "viewer frame rate");
  f.Add("--kernel", &o.kernel, "viewer kernel (default: lfview's)");
  f.Add("--compare-stride", &o.compare_stride, "compare every k-th logged frame");
  f.Add("--max-frames-compared", &o.max_frames_compared,
        "compare at most this many frames per policy, evenly spread (0: no limit)");
  AddSupersampleFlag(&f, &o.supersample);
  AddWorkerThreadsFlag(&f, &o.threads, "the ground truth");
  f.Add("--keep", &o.keep, "keep the viewer's frames (DIR/<policy>/frames/)");
  f.Add("--simulate-bandwidth", &o.simulate_bandwidth,
        "do not try network namespaces: pace through a user-space relay on loopback");
  f.Add("--viewer-args", &o.viewer_args, "extra lfview flags, space-separated (e.g. '--renderer cpu')");
  AddProductBinaryFlag(&f, "lfserve", &o.lfserve_bin);
  AddProductBinaryFlag(&f, "lfview", &o.lfview_bin);
  f.Add("--plot-script", &o.plot_script, "the plotting script (python3 + matplotlib)");
  f.Add("--no-plots", &o.no_plots, "skip the plot");
  f.Add("--json", &o.json, "print the summary JSON on stdout");
  f.Add("--quiet", &o.quiet, "no progress on stderr");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  for (const auto& [flag, v] : {std::pair{"--model", &o.model}, std::pair{"--scene", &o.scene},
                                std::pair{"--camera-trace", &o.camera_trace},
                                std::pair{"--bandwidth-trace", &o.bandwidth_trace}, std::pair{"--out", &o.out}}) {
    if (v->empty()) {
      std::fprintf(stderr, "lftool eval-session: %s is required (see --help)\n", flag);
      return 2;
    }
  }
  if (o.width < 16 || o.height < 16 || o.width > 4096 || o.height > 4096) {
    std::fprintf(stderr, "lftool eval-session: --width and --height must be in 16..4096\n");
    return 2;
  }
  if (o.duration_ms < 100 || o.duration_ms > 3600000) {
    std::fprintf(stderr, "lftool eval-session: --duration-ms must be in 100..3600000\n");
    return 2;
  }
  if (!(o.target_fps > 0 && o.target_fps <= 240) || o.compare_stride < 1 || o.max_frames_compared < 0) {
    std::fprintf(stderr,
                 "lftool eval-session: --target-fps must be in (0, 240], --compare-stride >= 1, "
                 "--max-frames-compared >= 0\n");
    return 2;
  }
  return -1;
}

// What the sessions need from outside, found and checked before anything
// starts, so a wrong file is named first.
struct Inputs {
  BandwidthTrace trace;
  std::string lfserve, lfview;
};

StatusOr<Inputs> CheckInputs(const Options& o) {
  std::error_code ec;
  if (!fs::is_regular_file(o.model, ec)) return Status::NotFound("--model " + o.model + ": no such model file");
  LF_ASSIGN_OR_RETURN(BandwidthTrace trace, BandwidthTrace::Load(o.bandwidth_trace));
  LF_RETURN_IF_ERROR(CheckCameraTrace(o.camera_trace));
  LF_ASSIGN_OR_RETURN(std::string lfserve, FindProductBinary(o.lfserve_bin, "lfserve"));
  LF_ASSIGN_OR_RETURN(std::string lfview, FindProductBinary(o.lfview_bin, "lfview"));
  if (!o.no_plots && !fs::exists(o.plot_script))
    return Status::NotFound("--plot-script " + o.plot_script + ": no such file (or pass --no-plots)");
  return Inputs{std::move(trace), std::move(lfserve), std::move(lfview)};
}

// lfserve serves a directory: DIR/models, with a symlink named after the model.
Status LinkModel(const Options& o, const std::string& models_dir, const std::string& name) {
  std::error_code ec;
  fs::create_directories(models_dir, ec);
  fs::remove(models_dir + "/" + name + ".lfm", ec);
  fs::create_symlink(fs::absolute(o.model), models_dir + "/" + name + ".lfm", ec);
  if (ec) return Status::IOError(models_dir + ": cannot link the model: " + ec.message());
  return Status::Ok();
}

// DIR/session.png from the policies' CSVs.
Status Plot(const Options& o, const std::string& name, const BandwidthTrace& trace, const std::vector<json>& results) {
  Say(o, "plotting " + o.out + "/session.png");
  std::vector<std::string> pargv = {"/usr/bin/python3", o.plot_script, "--out", o.out + "/session.png",
                                    "--trace", o.bandwidth_trace, "--title",
                                    name + ", " + trace.Describe() + " Mbit/s, " + results[0]["link"].get<std::string>()};
  for (const json& r : results) {
    pargv.push_back("--csv");
    pargv.push_back(r["policy"].get<std::string>() + "=" + r["csv"].get<std::string>());
  }
  auto pr = RunProcess(pargv, o.out, "plot", 120);
  if (!pr.ok()) return pr.status();
  if (pr->exit_code != 0)
    return Status::Internal("plot script failed (exit " + std::to_string(pr->exit_code) + ", log " + o.out +
                            "/plot.err): " + pr->err.substr(0, 400));
  return Status::Ok();
}

// The summary on stdout: the JSON with --json, else a table.
void PrintSummary(const Options& o, const json& summary, const std::vector<json>& results) {
  if (o.json) {
    std::printf("%s\n", summary.dump().c_str());
    return;
  }
  std::printf("%-14s %7s %9s %9s %8s %10s %10s %12s %s\n", "policy", "frames", "psnr_db", "ssim", "levels",
              "t_0.90_ms", "t_0.95_ms", "bytes", "link");
  for (const json& r : results) {
    auto t = [&](const char* k) {
      const json& v = r["time_to_ssim_ms"][k];
      return v.is_null() ? std::string("never") : Fmt("%.0f", v.get<double>());
    };
    std::printf("%-14s %7zu %9.2f %9.4f %8d %10s %10s %12llu %s\n", r["policy"].get<std::string>().c_str(),
                r["frames"].get<size_t>(), r["mean_psnr_db"].get<double>(), r["mean_ssim"].get<double>(),
                r["levels_complete"].get<int>(), t("0.90").c_str(), t("0.95").c_str(),
                r["bytes_received"].get<unsigned long long>(), r["link"].get<std::string>().c_str());
  }
  std::printf("wrote %s/session.json%s\n", o.out.c_str(), o.no_plots ? "" : (" and " + o.out + "/session.png").c_str());
}

}  // namespace

int RunEvalSession(int argc, char** argv) {
  Options o;
  if (int rc = ParseOptions(argc, argv, &o); rc >= 0) return rc;
  StatusOr<Inputs> in = CheckInputs(o);
  if (!in.ok()) return Fail(in.status());
  const BandwidthTrace* trace = &in->trace;
  Say(o, "loading scene " + o.scene + " for the ground truth");
  StatusOr<std::unique_ptr<GroundTruthCache>> truth = GroundTruthCache::Create(o.scene, o.threads, o.supersample);
  if (!truth.ok()) return Fail(Status::InvalidArgument("--scene " + o.scene + ": " + truth.status().message()));

  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) return Fail(Status::IOError("--out " + o.out + ": " + ec.message()));
  o.out = fs::absolute(o.out).lexically_normal().string();
  cleanup::InstallHandlers();
  std::string models_dir = o.out + "/models";
  std::string name = fs::path(o.model).stem().string();
  if (Status s = LinkModel(o, models_dir, name); !s.ok()) return Fail(s);

  Context ctx{o, *trace, in->lfserve, in->lfview, models_dir, name, truth->get()};
  std::vector<std::string> policies;
  if (o.policy == "all") policies.assign(std::begin(kPolicies), std::end(kPolicies));
  else policies.push_back(o.policy);

  bool fell_back = false;
  std::vector<json> results;
  for (const std::string& p : policies) {
    StatusOr<json> r = RunPolicy(ctx, p, &fell_back);
    if (!r.ok()) return Fail(r.status());
    (*r)["model"] = o.model;
    (*r)["scene"] = o.scene;
    (*r)["bandwidth_trace"] = o.bandwidth_trace;
    (*r)["mbit"] = trace->Describe();
    (*r)["camera_trace"] = o.camera_trace;
    (*r)["width"] = o.width;
    (*r)["height"] = o.height;
    results.push_back(std::move(*r));
  }
  json summary;
  if (o.policy == "all") {
    summary = json::object();
    for (const json& r : results) summary[r["policy"].get<std::string>()] = r;
  } else {
    summary = results[0];
  }
  std::string text = summary.dump(2) + "\n";
  if (Status s = WriteFileAtomic(o.out + "/session.json", {reinterpret_cast<const uint8_t*>(text.data()), text.size()});
      !s.ok())
    return Fail(s);
  Say(o, "ground truth: " + std::to_string((*truth)->renders()) + " renders for " +
             std::to_string((*truth)->lookups()) + " compared frames");

  if (!o.no_plots) {
    if (Status s = Plot(o, name, *trace, results); !s.ok()) return Fail(s);
  }
  PrintSummary(o, summary, results);
  return 0;
}

}  // namespace lf::tool
