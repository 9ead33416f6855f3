// lftool eval-session end to end: a tiny SPP model streamed through the shaped
// link (network namespaces + tc tbf as root where they work, else the paced
// relay) to headless lfview with a camera trace, under all three policies;
// the JSON keys, frames > 0, quality that rises as levels arrive, the CSV and
// plot, readable errors for bad input, and that the viewer's logged camera is
// the camera `lftool render` uses (a fully streamed frame agrees with it).
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "common/render/image_io.h"
#include "common/render/metrics.h"
#include "tests/tools/tool_process.h"

namespace {

using nlohmann::json;
using lf::testing::RunProgram;

class EvalSession : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(lf::testing::TempDir("eval_session"));
    std::string model = *dir_ + "/cube.lfm";
    auto r = RunProgram({LFBUILD_BIN, "spp", "--scene", "cube", "--level", "1", "--resolution", "24", "--quiet", "-o",
                         model},
                        *dir_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    // A camera that holds still (so quality over time is at one view), close
    // enough that the cube fills most of the frame.
    std::ofstream cam(*dir_ + "/camera.jsonl");
    cam << R"({"t_ms":0,"eye":[1.6,0.9,1.3],"target":[0,0,0],"up":[0,1,0],"fov_deg":45})" << "\n"
        << R"({"t_ms":3000,"eye":[1.6,0.9,1.3],"target":[0,0,0],"up":[0,1,0],"fov_deg":45})" << "\n";
    std::ofstream bw(*dir_ + "/bw.txt");
    bw << "# t_ms, mbit\n0, 0.4\n1000, 8\n";
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string* dir_;
};
std::string* EvalSession::dir_ = nullptr;

TEST_F(EvalSession, AllPoliciesOverTheShapedLink) {
  std::string out = *dir_ + "/run";
  auto r = RunProgram({LFTOOL_BIN, "eval-session", "--model", *dir_ + "/cube.lfm", "--scene", "cube", "--camera-trace",
                       *dir_ + "/camera.jsonl", "--bandwidth-trace", *dir_ + "/bw.txt", "--out", out, "--policy", "all",
                       "--duration-ms", "2600", "--width", "64", "--height", "64", "--target-fps", "15", "--kernel",
                       "constant", "--keep", "--json",
                       // The CPU renderer at the deepest level received: a test
                       // machine's software GL compiles shaders for seconds, and
                       // the frame-rate controller would choose depths by load.
                       "--viewer-args", "--renderer cpu --depth 9"},
                      *dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Which link was used is said on stderr.
  EXPECT_TRUE(r.err.find("link: netns") != std::string::npos || r.err.find("falling back") != std::string::npos) << r.err;
  json all = json::parse(r.out);
  for (const char* p : {"view", "breadth-first", "whole-file"}) {
    SCOPED_TRACE(p);
    ASSERT_TRUE(all.contains(p));
    const json& j = all[p];
    for (const char* k : {"frames", "duration_ms", "mean_psnr_db", "mean_ssim", "time_to_ssim_ms", "bytes_received",
                          "policy"})
      EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_EQ(j["policy"], p);
    EXPECT_GT(j["frames"].get<int>(), 5);
    EXPECT_GT(j["bytes_received"].get<double>(), 0);
    EXPECT_TRUE(j["time_to_ssim_ms"].contains("0.90"));
    EXPECT_TRUE(j["time_to_ssim_ms"].contains("0.95"));
    EXPECT_GT(j["duration_ms"].get<double>(), 1500);
    // Quality rises: the last compared frame is better than the first.
    std::ifstream csv(out + "/" + p + "/frames.csv");
    std::string header, line;
    std::getline(csv, header);
    EXPECT_EQ(header.rfind("t_ms,frame,psnr_db,ssim,levels_complete,bytes_received,mbit", 0), 0u) << header;
    std::vector<double> ssim, psnr, mbit;
    while (std::getline(csv, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      std::string c;
      while (std::getline(ss, c, ',')) f.push_back(c);
      ASSERT_GE(f.size(), 7u) << line;
      if (!f[3].empty()) {
        psnr.push_back(std::stod(f[2]));
        ssim.push_back(std::stod(f[3]));
      }
      mbit.push_back(std::stod(f[6]));
    }
    ASSERT_GE(ssim.size(), 2u);
    EXPECT_GT(ssim.back(), ssim.front() + 0.02);
    EXPECT_GT(psnr.back(), psnr.front() + 1.0);
    EXPECT_EQ(mbit.front(), 0.4);
    EXPECT_EQ(mbit.back(), 8);
  }
  std::ifstream png(out + "/session.png", std::ios::binary);
  char magic[4] = {};
  png.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");

  // The viewer's last frame (stream complete, camera still) against `lftool
  // render` of the same model at the logged camera: the same pixel rays.
  std::ifstream log(out + "/view/log.jsonl");
  std::string l, last;
  while (std::getline(log, l))
    if (!l.empty()) last = l;
  json f = json::parse(last);
  ASSERT_TRUE(f["complete"].get<bool>());
  auto v3 = [&](const char* k) {
    return std::to_string(f[k][0].get<double>()) + "," + std::to_string(f[k][1].get<double>()) + "," +
           std::to_string(f[k][2].get<double>());
  };
  std::string rendered = *dir_ + "/render.png";
  auto rr = RunProgram({LFTOOL_BIN, "render", *dir_ + "/cube.lfm", "--eye", v3("eye"), "--look", v3("target"), "--up",
                        v3("up"), "--fov", std::to_string(f["fov_deg"].get<double>()), "--width", "64", "--height",
                        "64", "--kernel", "constant", "--out", rendered},
                       *dir_);
  ASSERT_EQ(rr.exit_code, 0) << rr.err;
  auto a = lf::ReadImage(rendered);
  auto b = lf::ReadImage(out + "/view/frames/" + f["image"].get<std::string>());
  ASSERT_TRUE(a.ok() && b.ok());
  auto c = lf::CompareImages(*a, *b);
  ASSERT_TRUE(c.ok());
  EXPECT_GT(c->psnr_db, 35) << "viewer frame and lftool render disagree at the logged camera";
  EXPECT_GT(c->ssim, 0.97);
}

TEST_F(EvalSession, RelayFallbackStreamsToo) {
  // The user-space relay (what runs without root or netns), asked for directly.
  std::string out = *dir_ + "/relay";
  auto r = RunProgram({LFTOOL_BIN, "eval-session", "--model", *dir_ + "/cube.lfm", "--scene", "cube", "--camera-trace",
                       *dir_ + "/camera.jsonl", "--bandwidth-trace", *dir_ + "/bw.txt", "--out", out, "--policy", "view",
                       "--duration-ms", "2000", "--width", "48", "--height", "48", "--target-fps", "15", "--no-plots",
                       "--simulate-bandwidth", "--viewer-args", "--renderer cpu --depth 9", "--json"},
                      *dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("user-space relay on loopback"), std::string::npos) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["policy"], "view");
  EXPECT_EQ(j["link"], "relay");
  EXPECT_GT(j["frames"].get<int>(), 0);
  EXPECT_GT(j["bytes_received"].get<double>(), 40000);
  EXPECT_FALSE(j["time_to_ssim_ms"]["0.90"].is_string());
}

TEST_F(EvalSession, BadInputIsNamed) {
  std::string model = *dir_ + "/cube.lfm", cam = *dir_ + "/camera.jsonl", bw = *dir_ + "/bw.txt";
  auto run = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = {LFTOOL_BIN, "eval-session", "--out", *dir_ + "/bad", "--no-plots", "--quiet"};
    a.insert(a.end(), extra.begin(), extra.end());
    return RunProgram(a, *dir_);
  };
  auto missing = run({"--model", *dir_ + "/none.lfm", "--scene", "cube", "--camera-trace", cam, "--bandwidth-trace", bw});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("none.lfm"), std::string::npos) << missing.err;
  std::ofstream(*dir_ + "/bad-bw.txt") << "0, 25\n500, fast\n";
  auto badbw = run({"--model", model, "--scene", "cube", "--camera-trace", cam, "--bandwidth-trace", *dir_ + "/bad-bw.txt"});
  EXPECT_EQ(badbw.exit_code, 1);
  EXPECT_NE(badbw.err.find("bad-bw.txt:2"), std::string::npos) << badbw.err;
  auto scene = run({"--model", model, "--scene", "no-such-scene", "--camera-trace", cam, "--bandwidth-trace", bw});
  EXPECT_EQ(scene.exit_code, 1);
  EXPECT_NE(scene.err.find("no-such-scene"), std::string::npos) << scene.err;
  std::ofstream(*dir_ + "/bad-cam.jsonl") << R"({"t_ms":0})" << "\nnot json\n";
  auto badcam = run({"--model", model, "--scene", "cube", "--camera-trace", *dir_ + "/bad-cam.jsonl", "--bandwidth-trace", bw});
  EXPECT_EQ(badcam.exit_code, 1);
  EXPECT_NE(badcam.err.find("bad-cam.jsonl:2"), std::string::npos) << badcam.err;
  auto usage = run({"--model", model});
  EXPECT_EQ(usage.exit_code, 2);
  EXPECT_NE(usage.err.find("required"), std::string::npos) << usage.err;
}

}  // namespace
