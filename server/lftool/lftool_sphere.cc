// lftool sphere: geometry queries on the 2SP and SPP sphere subdivisions.
//
//   lftool sphere stats  --generator 2sp|spp --level L [--json]
//   lftool sphere locate --generator 2sp|spp --level L  < points.txt
//   lftool sphere raster --generator 2sp|spp --level L --width W --height H
//                        --eye X,Y,Z --fov DEG --out FILE.png
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/geometry/camera.h"
#include "common/geometry/locator.h"
#include "common/geometry/patch_map.h"
#include "common/geometry/sphere.h"
#include "common/render/image.h"
#include "common/render/image_io.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "common/util/subcommands.h"
#include "server/lftool/commands.h"

namespace lf::tool {
namespace {

using geometry::Corners;
using geometry::Generator;
using geometry::PatchId;

constexpr int kMaxStatsLevel = 10;  // exhaustive: 2SP level 10 = 62.9M patches

int Fail(const char* cmd, const std::string& msg) {
  std::fprintf(stderr, "lftool sphere %s: error: %s\n", cmd, msg.c_str());
  return 2;
}

// Common --generator / --level handling.
struct GenLevel {
  std::string generator = "2sp";
  int level = 5;
  Generator g = Generator::k2SP;
  void AddTo(Flags* f) {
    f->AddChoice("--generator", &generator, {"2sp", "spp"},
                 "2sp: 60-face pentakis-dodecahedron generator; spp: icosahedron (pencils)");
    f->Add("--level", &level, "subdivision level (patches = faces * 4^level)");
  }
  bool Check(const char* cmd, int max_level, int* rc) {
    g = *geometry::ParseGenerator(generator);
    if (level < 0 || level > max_level) {
      *rc = Fail(cmd, "--level " + std::to_string(level) + " out of range [0, " + std::to_string(max_level) + "]");
      return false;
    }
    return true;
  }
};

struct Stats {
  double area_min = 1e300, area_max = 0, edge_ratio = 0, radius = 0;
  long double area_sum = 0;
};

void Accumulate(const Corners& c, Stats* s) {
  double a = geometry::SphericalArea(c);
  s->area_sum += a;
  s->area_min = std::min(s->area_min, a);
  s->area_max = std::max(s->area_max, a);
  double e0 = geometry::Angle(c[1], c[2]), e1 = geometry::Angle(c[2], c[0]), e2 = geometry::Angle(c[0], c[1]);
  s->edge_ratio = std::max(s->edge_ratio, std::max({e0, e1, e2}) / std::min({e0, e1, e2}));
  s->radius = std::max(s->radius, geometry::AngularRadius(c));
}

void Walk(const Corners& c, int depth, Stats* s) {
  if (depth == 0) return Accumulate(c, s);
  for (const Corners& child : geometry::ChildCorners(c)) Walk(child, depth - 1, s);
}

int RunStats(int argc, char** argv) {
  Flags f("lftool sphere stats",
          "Uniformity of a sphere subdivision, over all patches of one level: exact spherical\n"
          "areas relative to 4*pi/patches, the largest edge-length ratio within a patch, and\n"
          "the largest angle from a patch's centre (normalised vertex centroid) to its corners.");
  GenLevel gl;
  bool json = false;
  gl.AddTo(&f);
  f.Add("--json", &json, "print one JSON object instead of a table");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  int rc = 0;
  if (!gl.Check("stats", kMaxStatsLevel, &rc)) return rc;
  Stats s;
  for (int face = 0; face < geometry::TopFaces(gl.g); ++face) Walk(geometry::TopCorners(gl.g, face), gl.level, &s);
  const uint64_t n = geometry::PatchCount(gl.g, gl.level);
  const double mean = 4 * M_PI / static_cast<double>(n);
  nlohmann::ordered_json j;
  j["generator"] = gl.generator;
  j["level"] = gl.level;
  j["patches"] = n;
  j["area_min_ratio"] = s.area_min / mean;
  j["area_max_ratio"] = s.area_max / mean;
  j["area_sum"] = static_cast<double>(s.area_sum);
  j["max_edge_ratio"] = s.edge_ratio;
  j["angular_radius_deg"] = s.radius * 180 / M_PI;
  j["centre"] = "normalized vertex centroid";
  if (json) {
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("generator            %s\n", gl.generator.c_str());
    std::printf("level                %d\n", gl.level);
    std::printf("patches              %llu\n", static_cast<unsigned long long>(n));
    std::printf("area min / mean      %.4f\n", s.area_min / mean);
    std::printf("area max / mean      %.4f\n", s.area_max / mean);
    std::printf("area sum             %.15f (4 pi = %.15f)\n", static_cast<double>(s.area_sum), 4 * M_PI);
    std::printf("max edge ratio       %.4f\n", s.edge_ratio);
    std::printf("angular radius       %.4f deg (centre: normalised vertex centroid)\n", s.radius * 180 / M_PI);
  }
  return 0;
}

// "x y z" with nothing else but blanks; false otherwise.
bool ParsePoint(const std::string& line, glm::dvec3* p) {
  const char* s = line.c_str();
  for (int k = 0; k < 3; ++k) {
    char* end = nullptr;
    double v = std::strtod(s, &end);
    if (end == s) return false;
    (*p)[k] = v;
    s = end;
  }
  while (*s == ' ' || *s == '\t' || *s == '\r') ++s;
  return *s == '\0';
}

std::string Json17(const glm::dvec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "[%.17g,%.17g,%.17g]", v.x, v.y, v.z);
  return buf;
}

int RunLocate(int argc, char** argv) {
  Flags f("lftool sphere locate",
          "Reads points as 'x y z' lines on standard input (any nonzero length: only the\n"
          "direction matters) and prints one JSON line per input line:\n"
          "  {\"line\":N,\"id\":ID,\"level\":L,\"dense\":D,\"vertices\":[[x,y,z],[x,y,z],[x,y,z]]}\n"
          "(id: PatchId bits (q << 6) | face, see common/geometry/patch_id.h; dense: index in\n"
          "[0, patches); vertices: the patch's corners, counter-clockwise, 17 significant\n"
          "digits). A bad line prints {\"line\":N,\"error\":\"...\"} and the tool goes on;\n"
          "the exit status is 1 if any line was bad.");
  GenLevel gl;
  gl.AddTo(&f);
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  int rc = 0;
  if (!gl.Check("locate", geometry::kMaxLevel, &rc)) return rc;
  geometry::Locator loc(gl.g, gl.level);
  std::string line;
  int64_t n = 0;
  bool bad = false;
  while (std::getline(std::cin, line)) {
    ++n;
    glm::dvec3 p;
    std::string error;
    PatchId id;
    if (!ParsePoint(line, &p)) {
      error = "expected three numbers 'x y z'";
    } else if ((id = loc.Locate(p, gl.level)).is_none()) {
      error = "not a finite nonzero direction";
    }
    if (!error.empty()) {
      nlohmann::ordered_json e;
      e["line"] = n;
      e["error"] = error;
      e["input"] = line.substr(0, 200);
      std::printf("%s\n", e.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
      bad = true;
      continue;
    }
    Corners c = geometry::PatchCorners(gl.g, id);
    std::printf("{\"line\":%lld,\"id\":%llu,\"level\":%d,\"dense\":%llu,\"vertices\":[%s,%s,%s]}\n",
                static_cast<long long>(n), static_cast<unsigned long long>(id.id()), gl.level,
                static_cast<unsigned long long>(id.Dense()), Json17(c[0]).c_str(), Json17(c[1]).c_str(),
                Json17(c[2]).c_str());
  }
  return bad ? 1 : 0;
}

int RunRaster(int argc, char** argv) {
  Flags f("lftool sphere raster",
          "Draws the patch map (the paper's figure 2): each pixel whose ray meets the unit\n"
          "sphere gets the hashed colour of the patch containing the ray's entry point, using\n"
          "the culled ray-sphere raster and the locator. Writes an 8-bit RGB PNG atomically.");
  GenLevel gl;
  gl.level = 3;
  int width = 300, height = 300, threads = 0;
  std::array<double, 3> eye{0, 0.4, 2.6}, target{0, 0, 0}, up{0, 1, 0};
  double fov = 50;
  std::string out;
  gl.AddTo(&f);
  AddImageSizeFlags(&f, &width, &height);
  AddCameraPoseFlags(&f, &eye, &target, &up, &fov);
  AddWorkerThreadsFlag(&f, &threads);
  f.Add("--out", &out, "output PNG file");
  f.Require("--out");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  int rc = 0;
  if (!gl.Check("raster", geometry::kMaxLevel, &rc)) return rc;
  if (width < 1 || width > 16384 || height < 1 || height > 16384)
    return Fail("raster", "--width and --height must be in [1, 16384]");
  if (!(fov > 0 && fov < 180)) return Fail("raster", "--fov must be in (0, 180) degrees");
  if (threads < 0) return Fail("raster", "--threads must be >= 0");
  Camera cam = Camera::LookAt({eye[0], eye[1], eye[2]}, {target[0], target[1], target[2]}, {up[0], up[1], up[2]}, fov,
                              width, height);
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(cam.eye[k]) || !std::isfinite(cam.target[k]) || !std::isfinite(cam.up[k]))
      return Fail("raster", "--eye, --target and --up must be finite");
  if (cam.eye == cam.target) return Fail("raster", "--eye must differ from --target");
  if (glm::length(cam.up) == 0) return Fail("raster", "--up must be nonzero");

  geometry::Locator loc(gl.g, gl.level);
  Image8 img(width, height);
  auto t0 = std::chrono::steady_clock::now();
  geometry::RasterStats st = geometry::RenderPatchMap(loc, gl.level, cam, img.rgb.data(), threads);
  double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::error_code ec;  // create the output's directory if it is missing
  std::filesystem::path parent = std::filesystem::path(out).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  if (ec) return Fail("raster", "cannot create directory " + parent.string() + ": " + ec.message());
  Status s = WritePng8(out, img);
  if (!s.ok()) return Fail("raster", s.ToString());
  nlohmann::ordered_json j;
  j["out"] = out;
  j["generator"] = gl.generator;
  j["level"] = gl.level;
  j["width"] = width;
  j["height"] = height;
  j["pixels_hit"] = st.pixels_hit;
  j["pixels_tested"] = st.pixels_tested;
  j["render_ms"] = ms;
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

void Usage(FILE* out) {
  std::fputs(
      "Usage: lftool sphere SUBCOMMAND [flags]\n\n"
      "Geometry of the 2SP and SPP sphere subdivisions.\n\n"
      "Subcommands:\n"
      "  stats    uniformity of one level (areas, edge ratio, angular radius)\n"
      "  locate   points on stdin -> patch id and corners (JSON lines)\n"
      "  raster   draw the patch map to a PNG\n\n"
      "Run 'lftool sphere SUBCOMMAND --help' for its flags.\n",
      out);
}

}  // namespace

int RunSphere(int argc, char** argv) {
  static const Subcommand kSubcommands[] = {{"stats", RunStats}, {"locate", RunLocate}, {"raster", RunRaster}};
  return RunSubcommand({"lftool sphere", "subcommand", Usage}, kSubcommands, argc, argv);
}

}  // namespace lf::tool
