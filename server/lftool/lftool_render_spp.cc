// lftool render for SPP models (render_hooks.h): one frame, or the accuracy
// sweep over the 8 standard viewpoints against the ground truth.
//
//   lftool render --model m.lfm --eye 2,1,2 --out f.png --kernel linear-small --depth-correct
//   lftool render --model m.lfm --scene spheres --standard-views --width 128 --height 128
//                 --levels 2,3 --configs constant,constant+dc@64/0.5,linear-large --json
#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/model_file.h"
#include "common/model/spp_model.h"
#include "common/render/image_io.h"
#include "common/render/metrics.h"
#include "common/render/render_spp.h"
#include "common/util/file.h"
#include "common/util/flags.h"
#include "server/lftool/render_hooks.h"

namespace lf::tool {

namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "lftool render: %s\n", s.ToString().c_str());
  return 1;
}

struct Config {
  std::string text;
  SppRenderOptions opt;
};

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

// KERNEL[+dc[@TMAX/TMIN]]
StatusOr<Config> ParseConfig(const std::string& text, const SppRenderOptions& base) {
  Config c;
  c.text = text;
  c.opt = base;
  std::string k = text, rest;
  size_t plus = text.find('+');
  if (plus != std::string::npos) {
    k = text.substr(0, plus);
    rest = text.substr(plus + 1);
  }
  auto kernel = ParseSppKernel(k);
  if (!kernel) return Status::InvalidArgument("--configs: unknown kernel '" + k + "' in '" + text + "'");
  c.opt.kernel = *kernel;
  c.opt.depth_correct = false;
  if (!rest.empty()) {
    std::string t;
    size_t at = rest.find('@');
    if (at != std::string::npos) {
      t = rest.substr(at + 1);
      rest = rest.substr(0, at);
    }
    if (rest != "dc") return Status::InvalidArgument("--configs: expected '+dc' in '" + text + "'");
    c.opt.depth_correct = true;
    if (!t.empty()) {
      auto parts = Split(t, '/');
      if (parts.size() != 2 || !ParseDouble(parts[0], &c.opt.tmax) || !ParseDouble(parts[1], &c.opt.tmin))
        return Status::InvalidArgument("--configs: expected @TMAX/TMIN in '" + text + "'");
    }
  }
  return c;
}

Status CheckOptions(const SppRenderOptions& o) {
  if (!(o.tmax > 0)) return Status::InvalidArgument("--tmax must be > 0 pixels^2");
  if (!(o.tmin > 0) || o.tmin > o.tmax) return Status::InvalidArgument("--tmin must be in (0, tmax]");
  if (!(o.depth_tolerance > 0)) return Status::InvalidArgument("--depth-tolerance must be > 0");
  return Status::Ok();
}

nlohmann::json StatsJson(const SppRenderStats& s) {
  return {{"nodes_visited", s.nodes_visited}, {"pencils_drawn", s.pencils_drawn}, {"triangles", s.triangles},
          {"marches", s.marches},             {"march_steps", s.march_steps},     {"pixels", s.pixels},
          {"max_angle_deg", s.max_angle_deg}, {"level_drawn", s.level_drawn},     {"depth_corrected", s.depth_corrected},
          {"dropped", s.dropped}};
}

// Ground truth of the standard views, cached as EXR in `dir` when given.
StatusOr<std::vector<Image>> Truth(const std::string& scene_name, const std::vector<Camera>& cams, int ss,
                                   int threads, const std::string& dir) {
  if (!dir.empty()) {  // made before any tracing, so a bad directory fails at once
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) return Status::IOError("--truth-dir " + dir + ": cannot create: " + ec.message());
  }
  std::vector<Image> out(cams.size());
  std::vector<bool> have(cams.size(), false);
  std::string tag = scene_name.substr(scene_name.find_last_of('/') + 1);
  for (char& ch : tag)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  auto path = [&](size_t i) {
    return dir + "/truth-" + tag + "-" + std::to_string(cams[i].width) + "x" + std::to_string(cams[i].height) + "-s" +
           std::to_string(ss) + "-" + std::to_string(i) + ".exr";
  };
  bool all = !dir.empty();
  if (!dir.empty())
    for (size_t i = 0; i < cams.size(); ++i) {
      auto img = ReadImage(path(i));
      if (img.ok() && img->width == cams[i].width && img->height == cams[i].height) {
        out[i] = std::move(img).value();
        have[i] = true;
      } else {
        all = false;
      }
    }
  if (all) return out;
  LF_ASSIGN_OR_RETURN(Scene scene, LoadScene(scene_name));
  LF_ASSIGN_OR_RETURN(std::unique_ptr<Tracer> tracer, Tracer::Create(std::move(scene)));
  for (size_t i = 0; i < cams.size(); ++i) {
    if (have[i]) continue;
    out[i] = RenderGroundTruth(*tracer, cams[i], threads, ss);
    if (!dir.empty()) LF_RETURN_IF_ERROR(WriteExr(path(i), out[i]));
  }
  return out;
}

// One frame to req.out (and its PSNR / SSIM with --scene).
int RenderOne(const std::string& model_path, const RenderRequest& req, const SppRenderOptions& opt,
              const model::SppModel& m, const SppRenderer& renderer, double load_s) {
  Camera cam;
  if (!req.OutputCamera(&cam)) return 2;
  if (opt.depth_correct && !m.has_depth())
    std::fprintf(stderr, "lftool render: warning: the model has no depth maps (plane %s); --depth-correct ignored\n",
                 model::SppPlaneName(m.plane()));
  SppRenderStats st;
  auto t1 = std::chrono::steady_clock::now();
  Image img = renderer.Render(cam, opt, &st);
  double render_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  if (Status s = WriteImage(req.out, img); !s.ok()) return Fail(s);
  nlohmann::json j = {{"kind", "spp"},          {"model", model_path},   {"out", req.out},
                      {"width", cam.width},    {"height", cam.height}, {"kernel", SppKernelName(opt.kernel)},
                      {"depth_correct", opt.depth_correct}, {"tmax", opt.tmax}, {"tmin", opt.tmin},
                      {"level", opt.level},     {"pencils_received", m.pencil_count()},
                      {"load_seconds", load_s}, {"render_seconds", render_s}, {"stats", StatsJson(st)}};
  if (!req.scene.empty()) {
    auto truth = Truth(req.scene, {cam}, req.supersample, req.threads, "");
    if (!truth.ok()) return Fail(truth.status());
    auto cmp = CompareImages((*truth)[0], img);
    if (!cmp.ok()) return Fail(cmp.status());
    j["psnr_db"] = cmp->psnr_db;
    j["ssim"] = cmp->ssim;
  }
  if (req.json) std::printf("%s\n", j.dump().c_str());
  else
    std::fprintf(stderr, "lftool render: %s: %dx%d, %lld triangles, %.4f s -> %s\n", model_path.c_str(), cam.width,
                 cam.height, static_cast<long long>(st.triangles), render_s, req.out.c_str());
  return 0;
}

// The sweep's levels and configurations (defaults: opt's level, kernel and depth correction).
Status ParseSweep(const std::string& levels_text, const std::string& configs_text, const SppRenderOptions& opt,
                  std::vector<int>* levels, std::vector<Config>* configs) {
  for (const auto& t : Split(levels_text, ',')) {
    int64_t v;
    if (!ParseInt64(t, &v) || v < -1 || v > model::kSppMaxLevel)
      return Status::InvalidArgument("--levels: bad level '" + t + "'");
    levels->push_back(static_cast<int>(v));
  }
  if (levels->empty()) levels->push_back(opt.level);
  if (configs_text.empty()) {
    configs->push_back({std::string(SppKernelName(opt.kernel)) + (opt.depth_correct ? "+dc" : ""), opt});
    return Status::Ok();
  }
  for (const auto& t : Split(configs_text, ',')) {
    LF_ASSIGN_OR_RETURN(Config c, ParseConfig(t, opt));
    if (Status s = CheckOptions(c.opt); !s.ok()) return s.WithContext(t);
    configs->push_back(c);
  }
  return Status::Ok();
}

// One sweep row: configuration c at `level` over every view, against the truth.
StatusOr<nlohmann::json> SweepRow(const SppRenderer& renderer, const std::vector<Camera>& cams,
                                  const std::vector<Image>& truth, const Config& c, int level,
                                  const std::string& out_prefix) {
  SppRenderOptions o = c.opt;
  o.level = level;
  double psnr = 0, ssim = 0, psnr_min = 1e9, secs = 0, max_angle = 0;
  int64_t tris = 0, marches = 0, steps = 0;
  int level_drawn = 0;
  bool dc = false;
  for (size_t i = 0; i < cams.size(); ++i) {
    SppRenderStats st;
    auto t1 = std::chrono::steady_clock::now();
    Image img = renderer.Render(cams[i], o, &st);
    secs += std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    LF_ASSIGN_OR_RETURN(ImageComparison cmp, CompareImages(truth[i], img));
    psnr += cmp.psnr_db;
    ssim += cmp.ssim;
    psnr_min = std::min(psnr_min, cmp.psnr_db);
    tris += st.triangles;
    marches += st.marches;
    steps += st.march_steps;
    max_angle = std::max(max_angle, st.max_angle_deg);
    level_drawn = st.level_drawn;
    dc = st.depth_corrected;
    if (i == 0 && !out_prefix.empty()) {
      std::string name = c.text;
      for (char& ch : name)
        if (ch == '/' || ch == '@' || ch == '+') ch = '_';
      LF_RETURN_IF_ERROR(WritePng(out_prefix + std::to_string(level_drawn) + "-" + name + ".png", img));
    }
  }
  double n = static_cast<double>(cams.size());
  return nlohmann::json{{"level", level_drawn},
                        {"config", c.text},
                        {"kernel", SppKernelName(o.kernel)},
                        {"depth_correct", dc},
                        {"tmax", o.tmax},
                        {"tmin", o.tmin},
                        {"psnr_mean", psnr / n},
                        {"psnr_min", psnr_min},
                        {"ssim_mean", ssim / n},
                        {"render_ms_mean", 1e3 * secs / n},
                        {"triangles_mean", tris / n},
                        {"steps_per_march", marches ? double(steps) / marches : 0.0},
                        {"max_angle_deg", max_angle}};
}

}  // namespace

int RenderModelSpp(const std::string& model_path, int argc, char** argv) {
  Flags flags("lftool render (SPP model)",
              "Renders an SPP light field (lfbuild spp) from a perspective camera: pencil\n"
              "triangles texture-mapped from the pencils' images, with a reconstruction kernel\n"
              "and optional depth correction. With --standard-views and --scene, renders the 8\n"
              "standard viewpoints for every --levels x --configs entry and compares each with\n"
              "the ground truth (PSNR, SSIM).");
  RenderRequest req;
  AddRenderFlags(&flags, &req);
  std::vector<std::string> positional;
  flags.AllowPositional("MODEL", &positional);
  std::string kernel = "constant", levels_text, configs_text, truth_dir, out_prefix;
  SppRenderOptions opt;
  bool standard = false;
  int64_t chunks = -1;
  flags.AddChoice("--kernel", &kernel, {"constant", "linear-small", "linear-large"}, "reconstruction kernel");
  flags.Add("--depth-correct", &opt.depth_correct, "march corner rays through the depth maps (plane depth or multi)");
  flags.Add("--tmax", &opt.tmax, "depth correction: split screen triangles larger than this (pixels^2)");
  flags.Add("--tmin", &opt.tmin, "depth correction: split disagreeing triangles down to this (pixels^2)");
  flags.Add("--depth-tolerance", &opt.depth_tolerance,
            "depth correction, texels: a triangle (area in (tmin, tmax]) splits where its corner depths differ by "
            "more than this and the depth map leaves the corners' plane by more than 1/8 of it (a flat sloped "
            "surface does not split); linear kernels drop a neighbour pencil's sample whose depth is off by more "
            "than twice it");
  flags.Add("--level", &opt.level, "deepest pencil level to draw (-1 = all received)");
  flags.Add("--chunks", &chunks, "use only the first N chunks (a progressive prefix; -1 = all)");
  flags.Add("--standard-views", &standard, "accuracy sweep over the 8 standard viewpoints (needs --scene)");
  flags.Add("--levels", &levels_text, "--standard-views: comma-separated levels (default: --level)");
  flags.Add("--configs", &configs_text,
            "--standard-views: comma-separated KERNEL[+dc[@TMAX/TMIN]] (default: --kernel, --depth-correct)");
  flags.Add("--truth-dir", &truth_dir, "--standard-views: cache ground-truth EXRs in this directory");
  flags.Add("--out-prefix", &out_prefix, "--standard-views: write view 0 of every row as PREFIX<level>-<config>.png");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  opt.threads = req.threads;
  opt.kernel = *ParseSppKernel(kernel);
  opt.measure_angles = true;  // lftool reports max_angle_deg for every kernel
  if (Status s = CheckOptions(opt); !s.ok()) return Fail(s);

  auto t0 = std::chrono::steady_clock::now();
  StatusOr<codec::ModelReader> reader = codec::ModelReader::Open(model_path);
  if (!reader.ok()) return Fail(reader.status());
  StatusOr<model::SppModel> m = model::SppModel::FromReader(*reader, chunks < 0 ? SIZE_MAX : static_cast<size_t>(chunks));
  if (!m.ok()) return Fail(m.status());
  double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  SppRenderer renderer(*m);
  if (!standard) return RenderOne(model_path, req, opt, *m, renderer, load_s);

  // ---- accuracy sweep ----
  if (req.scene.empty()) {
    std::fprintf(stderr, "lftool render: --standard-views needs --scene (the ground truth)\n");
    return 2;
  }
  if (req.width <= 0 || req.height <= 0 || req.width > 4096 || req.height > 4096)
    return Fail(Status::InvalidArgument("--width and --height must be in 1..4096"));
  std::vector<int> levels;
  std::vector<Config> configs;
  if (Status s = ParseSweep(levels_text, configs_text, opt, &levels, &configs); !s.ok()) return Fail(s);
  std::vector<Camera> cams = StandardViewpoints(req.width, req.height);
  auto truth = Truth(req.scene, cams, req.supersample, req.threads, truth_dir);
  if (!truth.ok()) return Fail(truth.status());
  nlohmann::json rows = nlohmann::json::array();
  for (int level : levels) {
    for (const Config& c : configs) {
      StatusOr<nlohmann::json> row = SweepRow(renderer, cams, *truth, c, level, out_prefix);
      if (!row.ok()) return Fail(row.status());
      if (!req.json)
        std::fprintf(stderr, "level %d %-28s psnr %.2f dB ssim %.4f  %.1f ms\n", (*row)["level"].get<int>(),
                     c.text.c_str(), (*row)["psnr_mean"].get<double>(), (*row)["ssim_mean"].get<double>(),
                     (*row)["render_ms_mean"].get<double>());
      rows.push_back(std::move(row).value());
    }
  }
  nlohmann::json j = {{"kind", "spp_eval"}, {"model", model_path}, {"scene", req.scene},
                      {"views", cams.size()}, {"width", req.width}, {"height", req.height},
                      {"supersample", req.supersample}, {"leaf_pencils", m->LeafCount()},
                      {"images", m->pencil_count()}, {"rows", rows}};
  if (req.json) std::printf("%s\n", j.dump().c_str());
  return 0;
}
}  // namespace lf::tool
