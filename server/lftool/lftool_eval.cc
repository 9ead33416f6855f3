// lftool eval: the speed/accuracy sweep. For a scene and a grid of build and
// render parameters it measures, per point: model bytes, build time, time to
// stream over loopback (an lfserve on port 0 and lfload), render time, and PSNR
// / SSIM against the ground truth over the standard viewpoints
// (common/acquire/ground_truth.h). Writes DIR/eval.csv and DIR/eval.json and
// draws the plots with tools/eval/plots/trade_plots.py.
//
//   lftool eval --scene spheres --kinds 2sp,spp --levels 2,3 --thresholds 2e-4,1e-3
//               --codebooks 256,4096 --kernels constant,linear,linear-small
//               --depth-correct off,on --out /tmp/eval
//   lftool eval --tiny --scene spheres --out /tmp/eval-tiny
//
// It drives the product's binaries as subprocesses (lfbuild, lftool render,
// lfserve, lfload), found next to this lftool (or given by --lfbuild, ...), so
// every figure is what a user running those commands would see.
//
// Grid: build points are 2SP (level x threshold x codebook) and SPP (level x
// plane); render configurations are, per kind, the kernels it knows, and for
// SPP depth correction off / on x tmin x tmax. Every model is rendered with
// every configuration of its kind at full prefix; the first configuration of
// each kind also at every streaming prefix (levels 0..L, or --prefixes), whose
// time is when lfload held every chunk of those levels.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/acquire/ground_truth.h"
#include "common/codec/model_file.h"
#include "common/render/image_io.h"
#include "common/render/metrics.h"
#include "common/util/file.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "common/util/log.h"
#include "server/lftool/commands.h"
#include "server/lftool/session/subprocess.h"

namespace lf::tool {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) {
    if (!cur.empty()) out.push_back(cur);
  }
  return out;
}

// A number as a short, file-name-safe token: 0.0002 -> "0.0002", inf -> "inf".
std::string Num(double v) {
  if (std::isinf(v)) return "inf";
  char b[64];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// ---- Subprocesses (server/lftool/session/subprocess.h) -------------------------

StatusOr<ProcResult> Run(const std::vector<std::string>& argv, const std::string& log_dir, const std::string& tag) {
  return RunProcess(argv, log_dir, tag);
}

// Runs and requires exit 0 and (when want_json) one JSON object on stdout.
StatusOr<nlohmann::json> RunJson(const std::vector<std::string>& argv, const std::string& log_dir,
                                 const std::string& tag, double* seconds = nullptr) {
  LF_ASSIGN_OR_RETURN(ProcResult r, Run(argv, log_dir, tag));
  if (seconds) *seconds = r.seconds;
  std::string cmd = fs::path(argv[0]).filename().string() + (argv.size() > 1 ? " " + argv[1] : "");
  if (r.exit_code != 0) {
    std::string e = r.err.substr(0, 600);
    while (!e.empty() && e.back() == '\n') e.pop_back();
    return Status::Internal(cmd + " failed (exit " + std::to_string(r.exit_code) + ", log " + log_dir + "/" + tag +
                            ".err): " + e);
  }
  // The last non-empty line holds the JSON (progress may precede it on stderr only).
  std::string line, last;
  std::istringstream in(r.out);
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '{') last = line;
  }
  if (last.empty()) return Status::Internal(cmd + " printed no JSON (log " + log_dir + "/" + tag + ".out)");
  try {
    return nlohmann::json::parse(last);
  } catch (const std::exception& e) {
    return Status::Internal(cmd + " printed bad JSON: " + e.what());
  }
}

// ---- Finding the other binaries and the plot script: subprocess.h --------------

// ---- The grid ------------------------------------------------------------------

struct BuildPoint {
  std::string kind;  // "2sp" | "spp"
  int level = 0;
  double threshold = NAN;  // 2SP
  int codebook = 0;        // 2SP
  std::string plane;       // SPP
  std::string id;          // model name (file name without .lfm)
};

struct RenderConfig {
  std::string kernel;
  bool depth_correct = false;
  double tmin = NAN, tmax = NAN;
  std::string Label() const {
    std::string s = kernel;
    if (depth_correct) s += "+dc@" + Num(tmax) + "/" + Num(tmin);
    return s;
  }
};

struct ModelFacts {
  uint64_t bytes = 0;
  uint64_t nodes = 0;                 // ModelHeader.nodes_per_level, summed
  std::vector<uint64_t> nodes_per_level;
  std::vector<uint32_t> chunks_per_level;
  std::vector<uint64_t> bytes_through_level;  // file-order stored bytes of levels <= l
  uint32_t levels = 0;                // levels holding chunks
  double build_s = 0;
  nlohmann::json build_json;
  std::vector<double> level_ms;       // lfload: time since connect when level l was held
  double stream_ms = 0;               // lfload: time to complete
};

struct Row {
  const BuildPoint* b = nullptr;
  RenderConfig rc;
  int prefix_level = 0;  // levels 0..prefix_level used
  bool full = false;     // prefix_level is the model's last level
  double prefix_bytes = 0, stream_ms = 0, render_ms = 0, psnr = 0, psnr_min = 0, ssim = 0;
};

struct EvalOptions {
  std::string scene, out;
  std::vector<std::string> kinds;
  std::vector<int> levels, spp_levels;
  std::vector<double> thresholds;
  std::vector<int> codebooks;
  std::vector<std::string> kernels, planes;
  std::vector<bool> depth_correct;
  std::vector<double> tmins, tmaxs;
  std::vector<int> prefixes;  // empty: all levels
  int views = kStandardViewpointCount;
  int width = 160, height = 160, supersample = 2, threads = 0;
  int rays_per_pair = 4, spp_resolution = 96;
  int stream_clients = 5;  // streams per model (medians)
  std::string build_2sp_extra, build_spp_extra;
};

template <class T>
Status ParseList(const std::string& flag, const std::string& text, std::vector<T>* out) {
  out->clear();
  for (const std::string& t : Split(text, ',')) {
    if constexpr (std::is_same_v<T, int>) {
      int64_t v;
      if (!ParseInt64(t, &v) || v < INT32_MIN || v > INT32_MAX) return Status::InvalidArgument(flag + ": '" + t + "' is not an integer");
      out->push_back(static_cast<int>(v));
    } else if constexpr (std::is_same_v<T, double>) {
      double v;
      if (t == "inf") v = INFINITY;
      else if (!ParseDouble(t, &v) || std::isnan(v)) return Status::InvalidArgument(flag + ": '" + t + "' is not a number");
      out->push_back(v);
    } else {
      out->push_back(t);
    }
  }
  if (out->empty()) return Status::InvalidArgument(flag + " is empty");
  return Status::Ok();
}

const std::vector<std::string> k2spKernels = {"constant", "linear"};
const std::vector<std::string> kSppKernels = {"constant", "linear-small", "linear-large"};

bool Has(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

std::vector<RenderConfig> ConfigsFor(const std::string& kind, const EvalOptions& o) {
  std::vector<RenderConfig> out;
  const auto& known = kind == "2sp" ? k2spKernels : kSppKernels;
  for (const std::string& k : o.kernels) {
    if (!Has(known, k)) continue;
    for (bool dc : o.depth_correct) {
      if (!dc) {
        out.push_back({k, false, NAN, NAN});
      } else if (kind == "spp") {  // 2SP has no depth correction
        for (double tmax : o.tmaxs)
          for (double tmin : o.tmins) out.push_back({k, true, tmin, tmax});
      }
    }
  }
  return out;
}

StatusOr<ModelFacts> ReadFacts(const std::string& path) {
  LF_ASSIGN_OR_RETURN(codec::ModelReader r, codec::ModelReader::Open(path));
  ModelFacts f;
  f.bytes = r.file_bytes().size();
  for (uint64_t n : r.header().nodes_per_level()) {
    f.nodes_per_level.push_back(n);
    f.nodes += n;
  }
  uint64_t base = r.file_bytes().size();
  for (const codec::ChunkInfo& c : r.chunks()) base = std::min<uint64_t>(base, c.offset);
  for (const codec::ChunkInfo& c : r.chunks()) {
    if (c.level >= f.chunks_per_level.size()) {
      f.chunks_per_level.resize(c.level + 1, 0);
      f.bytes_through_level.resize(c.level + 1, 0);
    }
    f.chunks_per_level[c.level]++;
    f.bytes_through_level[c.level] = c.offset + c.stored_size - base;
  }
  for (size_t l = 1; l < f.bytes_through_level.size(); ++l)
    f.bytes_through_level[l] = std::max(f.bytes_through_level[l], f.bytes_through_level[l - 1]);
  f.levels = static_cast<uint32_t>(f.chunks_per_level.size());
  return f;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

int Fail(const Status& s) {
  std::fprintf(stderr, "lftool eval: %s\n", s.ToString().c_str());
  return 1;
}

int Usage(const std::string& m) {
  std::fprintf(stderr, "lftool eval: %s\n", m.c_str());
  return 2;
}

// One sweep's state, filled phase by phase (RunEval calls them in order).
struct Sweep {
  EvalOptions o;
  std::string lfbuild, lfserve, lfload, self, plot_script = EvalPlotScript("trade_plots.py");
  bool no_plots = false, keep = false;
  std::string dir, models_dir, renders, logs, truth_dir;
  Clock::time_point t_all;
  std::vector<Camera> cams;
  std::vector<Image> truth;
  std::vector<BuildPoint> builds;
  std::map<std::string, ModelFacts> facts;
  std::vector<Row> rows;
  int render_count = 0;

  std::vector<std::string> CameraArgs(const Camera& c) const;
  Status FindTools();
  Status RenderTruth();
  Status BuildModels();
  Status StreamModels();
  Status RenderRows();
  Status RenderRow(const BuildPoint& b, const RenderConfig& rc, int prefix, Row* row);
  Status WriteReports() const;
  Status Plot() const;
};

// The grid's list flags, as given on the command line.
struct GridText {
  std::string kinds = "2sp,spp", levels = "2,3", spp_levels, thresholds = "2e-4", codebooks = "4096",
              kernels = "constant,linear,linear-small", planes = "depth", dc = "off,on", tmins = "4", tmaxs = "64",
              prefixes;
};

// --tiny: a seconds-long grid; flags given explicitly still win.
void ApplyTinyDefaults(const Flags& f, GridText* g, EvalOptions* o) {
  auto dflt = [&](const char* flag, auto* var, auto value) {
    if (!f.WasSet(flag)) *var = value;
  };
  dflt("--levels", &g->levels, std::string("1,2"));
  dflt("--codebooks", &g->codebooks, std::string("64"));
  dflt("--kernels", &g->kernels, std::string("constant,linear-small"));
  dflt("--depth-correct", &g->dc, std::string("off"));
  dflt("--views", &o->views, 2);
  dflt("--width", &o->width, 48);
  dflt("--height", &o->height, 48);
  dflt("--supersample", &o->supersample, 1);
  dflt("--rays-per-pair", &o->rays_per_pair, 1);
  dflt("--spp-resolution", &o->spp_resolution, 24);
  dflt("--stream-clients", &o->stream_clients, 3);
}

// Parses and checks the grid's lists into `o` (InvalidArgument naming the flag).
Status ParseGrid(const GridText& g, EvalOptions* o) {
  if (Status s = ParseList("--kinds", g.kinds, &o->kinds); !s.ok()) return s;
  for (const auto& k : o->kinds)
    if (k != "2sp" && k != "spp") return Status::InvalidArgument("--kinds: unknown kind '" + k + "' (2sp, spp)");
  if (Status s = ParseList("--levels", g.levels, &o->levels); !s.ok()) return s;
  if (Status s = ParseList("--spp-levels", g.spp_levels.empty() ? g.levels : g.spp_levels, &o->spp_levels); !s.ok())
    return s;
  for (int l : o->levels)
    if (l < 0 || l > 12) return Status::InvalidArgument("--levels: " + std::to_string(l) + " is outside 0..12");
  if (Status s = ParseList("--thresholds", g.thresholds, &o->thresholds); !s.ok()) return s;
  for (double t : o->thresholds)
    if (t < 0) return Status::InvalidArgument("--thresholds must be >= 0");
  if (Status s = ParseList("--codebooks", g.codebooks, &o->codebooks); !s.ok()) return s;
  if (Status s = ParseList("--kernels", g.kernels, &o->kernels); !s.ok()) return s;
  for (const auto& k : o->kernels)
    if (!Has(k2spKernels, k) && !Has(kSppKernels, k))
      return Status::InvalidArgument("--kernels: unknown kernel '" + k + "' (constant, linear, linear-small, linear-large)");
  if (Status s = ParseList("--planes", g.planes, &o->planes); !s.ok()) return s;
  std::vector<std::string> dcs;
  if (Status s = ParseList("--depth-correct", g.dc, &dcs); !s.ok()) return s;
  for (const auto& d : dcs) {
    if (d != "on" && d != "off") return Status::InvalidArgument("--depth-correct: '" + d + "' is not on or off");
    o->depth_correct.push_back(d == "on");
  }
  if (Status s = ParseList("--tmin", g.tmins, &o->tmins); !s.ok()) return s;
  if (Status s = ParseList("--tmax", g.tmaxs, &o->tmaxs); !s.ok()) return s;
  if (!g.prefixes.empty()) {
    if (Status s = ParseList("--prefixes", g.prefixes, &o->prefixes); !s.ok()) return s;
  }
  if (o->stream_clients < 1 || o->stream_clients > 100) return Status::InvalidArgument("--stream-clients must be in 1..100");
  if (o->views < 1 || o->views > kStandardViewpointCount) return Status::InvalidArgument("--views must be in 1..8");
  if (o->width < 8 || o->height < 8 || o->width > 2048 || o->height > 2048) return Status::InvalidArgument("--width/--height must be in 8..2048");
  for (const std::string& kind : o->kinds) {
    if (ConfigsFor(kind, *o).empty()) return Status::InvalidArgument("no --kernels value applies to " + kind);
  }
  return Status::Ok();
}

Status Sweep::FindTools() {
  LF_ASSIGN_OR_RETURN(lfbuild, FindProductBinary(lfbuild, "lfbuild"));
  LF_ASSIGN_OR_RETURN(lfserve, FindProductBinary(lfserve, "lfserve"));
  LF_ASSIGN_OR_RETURN(lfload, FindProductBinary(lfload, "lfload"));
  std::error_code ec;
  self = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec) return Status::IOError("cannot find lftool itself (/proc/self/exe)");
  if (!no_plots && !fs::exists(plot_script)) return Status::NotFound("--plot-script " + plot_script + ": no such file");

  dir = o.out;
  models_dir = dir + "/models";
  renders = dir + "/renders";
  logs = dir + "/logs";
  truth_dir = dir + "/truth";
  for (const std::string& d : {dir, models_dir, renders, logs, truth_dir}) {
    fs::create_directories(d, ec);
    if (ec) return Status::IOError(d + ": " + ec.message());
  }
  return Status::Ok();
}

std::vector<std::string> Sweep::CameraArgs(const Camera& c) const {
  char fov[32];
  std::snprintf(fov, sizeof fov, "%.17g", c.fov_y_deg);
  char e[160], t[160], u[160];
  std::snprintf(e, sizeof e, "%.17g,%.17g,%.17g", c.eye.x, c.eye.y, c.eye.z);
  std::snprintf(t, sizeof t, "%.17g,%.17g,%.17g", c.target.x, c.target.y, c.target.z);
  std::snprintf(u, sizeof u, "%.17g,%.17g,%.17g", c.up.x, c.up.y, c.up.z);
  return std::vector<std::string>{"--eye", e, "--target", t, "--up", u, "--fov", fov,
                                  "--width", std::to_string(c.width), "--height", std::to_string(c.height),
                                  "--threads", std::to_string(o.threads)};
}

// 1. Ground truth over the standard viewpoints.
Status Sweep::RenderTruth() {
  cams = StandardViewpoints(o.width, o.height);
  cams.resize(static_cast<size_t>(o.views));
  for (size_t i = 0; i < cams.size(); ++i) {
    std::string path = truth_dir + "/view" + std::to_string(i) + ".exr";
    std::vector<std::string> a = {self, "render", "--scene", o.scene, "--out", path, "--supersample",
                                  std::to_string(o.supersample), "--json"};
    auto ca = CameraArgs(cams[i]);
    a.insert(a.end(), ca.begin(), ca.end());
    auto j = RunJson(a, logs, "truth" + std::to_string(i));
    if (!j.ok()) return j.status().WithContext("ground truth of view " + std::to_string(i));
    auto img = ReadImage(path);
    if (!img.ok()) return img.status();
    truth.push_back(std::move(img).value());
  }
  log::Info("eval_truth", {{"views", cams.size()}, {"seconds", Since(t_all)}});
  return Status::Ok();
}

// 2. Builds.
Status Sweep::BuildModels() {
  for (const std::string& kind : o.kinds) {
    if (kind == "2sp") {
      for (int l : o.levels)
        for (double t : o.thresholds)
          for (int cb : o.codebooks) {
            BuildPoint b{kind, l, t, cb, "", ""};
            b.id = "2sp_L" + std::to_string(l) + "_t" + Num(t) + "_cb" + std::to_string(cb);
            builds.push_back(b);
          }
    } else {
      for (int l : o.spp_levels)
        for (const std::string& p : o.planes) {
          BuildPoint b{kind, l, NAN, 0, p, ""};
          b.id = "spp_L" + std::to_string(l) + "_" + p;
          builds.push_back(b);
        }
    }
  }
  for (const BuildPoint& b : builds) {
    std::string path = models_dir + "/" + b.id + ".lfm";
    std::vector<std::string> a = {lfbuild, b.kind, "--scene", o.scene, "-o", path, "--json", "--quiet",
                                  "--threads", std::to_string(o.threads)};
    if (b.kind == "2sp") {
      a.insert(a.end(), {"--max-level", std::to_string(b.level), "--threshold", Num(b.threshold), "--codebook",
                         std::to_string(b.codebook), "--rays-per-pair", std::to_string(o.rays_per_pair)});
      for (const auto& x : Split(o.build_2sp_extra, ' ')) a.push_back(x);
    } else {
      a.insert(a.end(), {"--level", std::to_string(b.level), "--plane", b.plane, "--resolution",
                         std::to_string(o.spp_resolution)});
      for (const auto& x : Split(o.build_spp_extra, ' ')) a.push_back(x);
    }
    double secs = 0;
    auto j = RunJson(a, logs, "build_" + b.id, &secs);
    if (!j.ok()) return j.status().WithContext("building " + b.id);
    auto mf = ReadFacts(path);
    if (!mf.ok()) return mf.status();
    mf->build_s = secs;
    mf->build_json = *j;
    log::Info("eval_built", {{"model", b.id}, {"bytes", mf->bytes}, {"nodes", mf->nodes}, {"seconds", secs}});
    facts[b.id] = std::move(mf).value();
  }
  return Status::Ok();
}

// 3. Streaming over loopback: one lfserve for all models, one lfload client each.
Status Sweep::StreamModels() {
  ServerProcess server;
  if (Status s = server.Start({lfserve, "--listen", "127.0.0.1:0", "--models", models_dir, "--log-level", "warn"},
                              logs + "/lfserve.err", "listening on ");
      !s.ok())
    return s;
  for (const BuildPoint& b : builds) {
    // Clients one after another (spread over the ramp-up); the medians are reported.
    double ramp = 0.05 * o.stream_clients;
    auto j = RunJson({lfload, "--connect", server.address(), "--model", b.id, "--clients",
                      std::to_string(o.stream_clients), "--ramp-up", Num(ramp), "--decode", "--duration",
                      Num(120 + ramp), "--json"},
                     logs, "stream_" + b.id);
    if (!j.ok()) return j.status().WithContext("streaming " + b.id);
    ModelFacts& mf = facts[b.id];
    mf.stream_ms = (*j)["ttc_ms"]["p50"].get<double>();
    for (const auto& l : (*j)["level_ms"]) mf.level_ms.push_back(l["p50"].get<double>());
  }
  return Status::Ok();
}

// 4. Renders and comparisons.
Status Sweep::RenderRows() {
  for (const BuildPoint& b : builds) {
    const ModelFacts& mf = facts[b.id];
    std::string path = models_dir + "/" + b.id + ".lfm";
    std::vector<RenderConfig> configs = ConfigsFor(b.kind, o);
    for (size_t ci = 0; ci < configs.size(); ++ci) {
      const RenderConfig& rc = configs[ci];
      std::vector<int> pre;
      int last = static_cast<int>(mf.levels) - 1;
      if (ci == 0) {
        if (o.prefixes.empty()) {
          for (int l = 0; l <= last; ++l) pre.push_back(l);
        } else {
          for (int l : o.prefixes)
            if (l >= 0 && l < last) pre.push_back(l);
          pre.push_back(last);
        }
      } else {
        pre.push_back(last);
      }
      for (int p : pre) {
        Row row;
        row.b = &b;
        row.rc = rc;
        row.prefix_level = p;
        row.full = p == last;
        row.prefix_bytes = static_cast<double>(p < static_cast<int>(mf.bytes_through_level.size())
                                                   ? mf.bytes_through_level[p]
                                                   : mf.bytes);
        row.stream_ms = p < static_cast<int>(mf.level_ms.size()) ? mf.level_ms[p] : mf.stream_ms;
        if (Status s = RenderRow(b, rc, p, &row); !s.ok()) return s;
        rows.push_back(row);
      }
    }
    log::Info("eval_rendered", {{"model", b.id}, {"rows", rows.size()}, {"renders", render_count}});
  }
  return Status::Ok();
}

// One row: the model `b` at `prefix` with `rc`, over every view.
Status Sweep::RenderRow(const BuildPoint& b, const RenderConfig& rc, int p, Row* row) {
  const ModelFacts& mf = facts[b.id];
  std::string path = models_dir + "/" + b.id + ".lfm";
  std::error_code ec;
  double psnr = 0, ssim = 0, ms = 0, psnr_min = 1e9;
  for (size_t v = 0; v < cams.size(); ++v) {
    std::string tag = b.id + "_" + rc.Label() + "_p" + std::to_string(p) + "_v" + std::to_string(v);
    for (char& c : tag)
      if (c == '/' || c == '@' || c == '+') c = '-';
    std::string img_path = renders + "/" + tag + ".exr";
    std::vector<std::string> a = {self, "render", "--model", path, "--out", img_path, "--json",
                                  "--kernel", rc.kernel};
    auto ca = CameraArgs(cams[v]);
    a.insert(a.end(), ca.begin(), ca.end());
    if (b.kind == "2sp") {
      a.insert(a.end(), {"--levels", std::to_string(p + 1)});
    } else {
      uint64_t chunks = 0;
      for (int l = 0; l <= p && l < static_cast<int>(mf.chunks_per_level.size()); ++l) chunks += mf.chunks_per_level[l];
      a.insert(a.end(), {"--chunks", std::to_string(chunks)});
      if (rc.depth_correct) a.insert(a.end(), {"--depth-correct", "--tmin", Num(rc.tmin), "--tmax", Num(rc.tmax)});
    }
    auto j = RunJson(a, logs, "render_" + tag);
    if (!j.ok()) return j.status().WithContext("rendering " + tag);
    auto img = ReadImage(img_path);
    if (!img.ok()) return img.status();
    auto cmp = CompareImages(truth[v], *img);
    if (!cmp.ok()) return cmp.status().WithContext(tag);
    psnr += cmp->psnr_db;
    ssim += cmp->ssim;
    psnr_min = std::min(psnr_min, cmp->psnr_db);
    ms += (*j)["render_seconds"].get<double>() * 1000;
    if (!keep && v > 0) fs::remove(img_path, ec);
    ++render_count;
  }
  double n = static_cast<double>(cams.size());
  row->psnr = psnr / n;
  row->ssim = ssim / n;
  row->psnr_min = psnr_min;
  row->render_ms = ms / n;
  return Status::Ok();
}

// 5. CSV and JSON.
Status Sweep::WriteReports() const {
  std::string csv =
      "scene,kind,model,level,threshold,codebook,plane,kernel,depth_correct,tmin,tmax,prefix_level,full,"
      "bytes,prefix_bytes,nodes,build_s,stream_ms,stream_total_ms,render_ms,psnr_db,psnr_min_db,ssim\n";
  nlohmann::json jrows = nlohmann::json::array();
  auto nan_or = [](double v) { return std::isnan(v) ? std::string("") : Num(v); };
  for (const Row& r : rows) {
    const ModelFacts& mf = facts.at(r.b->id);
    char tail[512];
    std::snprintf(tail, sizeof tail, "%d,%d,%llu,%.0f,%llu,%.4f,%.3f,%.3f,%.3f,%.4f,%.4f,%.5f", r.prefix_level,
                  r.full ? 1 : 0, static_cast<unsigned long long>(mf.bytes), r.prefix_bytes,
                  static_cast<unsigned long long>(mf.nodes), mf.build_s, r.stream_ms, mf.stream_ms, r.render_ms,
                  r.psnr, r.psnr_min, r.ssim);
    csv += CsvField(o.scene) + "," + r.b->kind + "," + r.b->id + "," + std::to_string(r.b->level) + "," +
           nan_or(r.b->threshold) + "," + (r.b->kind == "2sp" ? std::to_string(r.b->codebook) : "") + "," +
           r.b->plane + "," + r.rc.kernel + "," + (r.rc.depth_correct ? "1" : "0") + "," + nan_or(r.rc.tmin) + "," +
           nan_or(r.rc.tmax) + "," + tail + "\n";
    jrows.push_back({{"kind", r.b->kind},
                     {"model", r.b->id},
                     {"level", r.b->level},
                     {"config", r.rc.Label()},
                     {"prefix_level", r.prefix_level},
                     {"full", r.full},
                     {"bytes", mf.bytes},
                     {"prefix_bytes", r.prefix_bytes},
                     {"nodes", mf.nodes},
                     {"build_s", mf.build_s},
                     {"stream_ms", r.stream_ms},
                     {"render_ms", r.render_ms},
                     {"psnr_db", r.psnr},
                     {"psnr_min_db", r.psnr_min},
                     {"ssim", r.ssim}});
  }
  nlohmann::json jmodels = nlohmann::json::object();
  for (const BuildPoint& b : builds) {
    const ModelFacts& mf = facts.at(b.id);
    jmodels[b.id] = {{"kind", b.kind},          {"level", b.level},
                     {"bytes", mf.bytes},       {"nodes", mf.nodes},
                     {"nodes_per_level", mf.nodes_per_level}, {"chunks_per_level", mf.chunks_per_level},
                     {"build_s", mf.build_s},   {"stream_ms", mf.stream_ms},
                     {"level_ms", mf.level_ms}, {"build", mf.build_json}};
  }
  nlohmann::json report = {{"scene", o.scene},
                           {"views", o.views},
                           {"width", o.width},
                           {"height", o.height},
                           {"supersample", o.supersample},
                           {"models", jmodels},
                           {"rows", jrows},
                           {"renders", render_count},
                           {"seconds", Since(t_all)}};
  auto bytes = [](const std::string& s) {
    return std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(s.data()), s.size());
  };
  if (Status s = WriteFileAtomic(dir + "/eval.csv", bytes(csv)); !s.ok()) return s;
  std::string js = report.dump(1) + "\n";
  if (Status s = WriteFileAtomic(dir + "/eval.json", bytes(js)); !s.ok()) return s;
  return Status::Ok();
}

// 6. Plots.
Status Sweep::Plot() const {
  auto r = Run({"/usr/bin/python3", plot_script, "--csv", dir + "/eval.csv", "--out", dir, "--title", o.scene}, logs,
               "plots");
  if (!r.ok()) return r.status();
  if (r->exit_code != 0) {
    return Status::Internal("plot script " + plot_script + " failed (exit " + std::to_string(r->exit_code) +
                            "): " + r->err.substr(0, 600));
  }
  return Status::Ok();
}

}  // namespace

int RunEval(int argc, char** argv) {
  Flags f("lftool eval",
          "Sweeps build and render parameters for a scene and measures, per point: bytes, build time,\n"
          "time to stream over loopback (lfserve on port 0 + lfload), render time, and PSNR / SSIM against\n"
          "the ground truth over the standard viewpoints. Writes DIR/eval.csv, DIR/eval.json and plots\n"
          "(tools/eval/plots/trade_plots.py). --tiny is a seconds-long grid for tests.");
  Sweep w;
  EvalOptions& o = w.o;
  GridText g;
  bool tiny = false;
  AddSceneFlag(&f, &o.scene, "the models' scene and ground truth");
  f.Add("--out", &o.out, "output directory (created; eval.csv, eval.json, *.png, models/, renders/, logs/)");
  f.Add("--kinds", &g.kinds, "model kinds: 2sp, spp or 2sp,spp");
  f.Add("--levels", &g.levels, "levels to build (2SP --max-level; SPP --level unless --spp-levels)");
  f.Add("--spp-levels", &g.spp_levels, "SPP pencil levels (default: --levels)");
  f.Add("--thresholds", &g.thresholds, "2SP refinement thresholds (inf = uniform)");
  f.Add("--codebooks", &g.codebooks, "2SP VQ codebook sizes (0 = no VQ)");
  f.Add("--planes", &g.planes, "SPP planes: center, fit, depth, multi (depth correction needs depth or multi)");
  f.Add("--kernels", &g.kernels, "render kernels; each applies to the kinds that know it (2SP: constant, linear; "
                                "SPP: constant, linear-small, linear-large)");
  f.Add("--depth-correct", &g.dc, "SPP depth correction: off, on or off,on");
  f.Add("--tmin", &g.tmins, "SPP depth correction --tmin values (pixels^2)");
  f.Add("--tmax", &g.tmaxs, "SPP depth correction --tmax values (pixels^2)");
  f.Add("--prefixes", &g.prefixes, "streaming prefixes to render, as last level held (default: every level)");
  f.Add("--views", &o.views, "standard viewpoints used (1..8)");
  AddImageSizeFlags(&f, &o.width, &o.height);
  AddSupersampleFlag(&f, &o.supersample);
  AddWorkerThreadsFlag(&f, &o.threads, "builds and renders");
  f.Add("--rays-per-pair", &o.rays_per_pair, "2SP build --rays-per-pair");
  f.Add("--spp-resolution", &o.spp_resolution, "SPP build --resolution");
  f.Add("--stream-clients", &o.stream_clients, "streams per model, one after another (times are their medians)");
  f.Add("--build-2sp-flags", &o.build_2sp_extra, "extra flags for lfbuild 2sp (space-separated)");
  f.Add("--build-spp-flags", &o.build_spp_extra, "extra flags for lfbuild spp (space-separated)");
  f.Add("--tiny", &tiny, "a tiny grid (levels 1,2, 64x64, 2 views, few rays) for tests; explicit flags still win");
  AddProductBinaryFlag(&f, "lfbuild", &w.lfbuild);
  AddProductBinaryFlag(&f, "lfserve", &w.lfserve);
  AddProductBinaryFlag(&f, "lfload", &w.lfload);
  f.Add("--plot-script", &w.plot_script, "the plotting script (python3)");
  f.Add("--no-plots", &w.no_plots, "write the CSV only");
  f.Add("--keep-renders", &w.keep, "keep every rendered image (default: only view 0 of each row)");
  f.Require("--scene");
  f.Require("--out");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;

  if (tiny) ApplyTinyDefaults(f, &g, &o);
  if (Status s = ParseGrid(g, &o); !s.ok()) return Usage(s.message());
  if (Status s = w.FindTools(); !s.ok()) return Fail(s);
  w.t_all = Clock::now();
  for (Status (Sweep::*phase)() : {&Sweep::RenderTruth, &Sweep::BuildModels, &Sweep::StreamModels, &Sweep::RenderRows}) {
    if (Status s = (w.*phase)(); !s.ok()) return Fail(s);
  }
  if (Status s = w.WriteReports(); !s.ok()) return Fail(s);
  if (!w.no_plots) {
    if (Status s = w.Plot(); !s.ok()) return Fail(s);
  }
  std::printf("%s\n", nlohmann::json({{"csv", w.dir + "/eval.csv"},
                                      {"json", w.dir + "/eval.json"},
                                      {"rows", w.rows.size()},
                                      {"models", w.builds.size()},
                                      {"renders", w.render_count},
                                      {"seconds", Since(w.t_all)}})
                          .dump()
                          .c_str());
  return 0;
}

}  // namespace lf::tool
