// lfview against a real lfserve on 127.0.0.1 (port 0) serving two small models
// built here with lfbuild: a 2SP and an SPP torus. Everything is asserted on
// lfview's JSON log and its frames, never by timing the test.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/lfview/camera_trace.h"
#include "common/render/image_io.h"
#include "common/render/metrics.h"
#include "tests/util/shell.h"

namespace {

namespace fs = std::filesystem;

using Result = lf::testing::ShellRun;  // rc, out (stdout + stderr)
constexpr auto Sh = lf::testing::RunShell;

std::vector<nlohmann::json> ReadLog(const std::string& path) {
  std::vector<nlohmann::json> v;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) v.push_back(nlohmann::json::parse(line));
  return v;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

lf::Image Load(const std::string& path) {
  auto img = lf::ReadImage(path);
  EXPECT_TRUE(img.ok()) << img.status().ToString();
  return img.ok() ? *img : lf::Image();
}

double Psnr(const std::string& a, const std::string& b) {
  auto c = lf::CompareImages(Load(a), Load(b));
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? c->psnr_db : 0;
}

// The last frame file of a run (frame_NNNNNN.<ext>, log lines = frames).
std::string LastFrame(const std::string& dir, size_t frames, const std::string& ext) {
  std::string n = std::to_string(frames - 1);
  return dir + "/frame_" + std::string(6 - n.size(), '0') + n + "." + ext;
}

class LfviewTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("lfview_it_" + std::to_string(getpid()));
    fs::create_directories(dir_);
    // The models are deterministic and kept in the build tree, so each test
    // process (ctest runs them one by one) builds them only the first time.
    std::string m = LFVIEW_TEST_MODELS;
    fs::create_directories(m);
    if (!fs::exists(m + "/t2.lfm")) {
      Result a = Sh(std::string(LFBUILD_BIN) + " 2sp --scene torus --max-level 2 --rays-per-pair 1 --codebook 64 "
                    "--zstd-level 3 --quiet -o " + m + "/t2.lfm");
      ASSERT_EQ(a.rc, 0) << a.out;
    }
    if (!fs::exists(m + "/tp.lfm")) {
      Result b = Sh(std::string(LFBUILD_BIN) + " spp --scene torus --level 2 --resolution 32 --zstd-level 3 --quiet -o " +
                    m + "/tp.lfm");
      ASSERT_EQ(b.rc, 0) << b.out;
    }
    StartServer();
  }
  static void StartServer() {
    std::string out = (dir_ / "serve.out").string();
    std::string cmd = std::string(LFSERVE_BIN) + " --listen 127.0.0.1:0 --models " + std::string(LFVIEW_TEST_MODELS) +
                      " --log-level warn > " + out + " 2>" + (dir_ / "serve.err").string() + " & echo $!";
    Result r = Sh(cmd);
    server_pid_ = std::atoi(r.out.c_str());
    for (int i = 0; i < 200 && address_.empty(); ++i) {
      usleep(25000);
      std::ifstream in(out);
      std::string w1, w2, addr;
      if (in >> w1 >> w2 >> addr && w1 == "listening") address_ = addr;
    }
    ASSERT_FALSE(address_.empty()) << "lfserve did not print its address";
  }
  static void TearDownTestSuite() {
    if (server_pid_ > 0) {
      kill(server_pid_, SIGTERM);
      for (int i = 0; i < 100 && kill(server_pid_, 0) == 0; ++i) usleep(20000);
    }
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  static std::string View(const std::string& args) {
    return std::string(LFVIEW_BIN) + " --connect " + address_ + " " + args;
  }
  static std::string Dir(const std::string& name) { return (dir_ / name).string(); }
  // lfview ARGS --out OUT --json-log OUT.jsonl must succeed (`what`: what a
  // failure means) and log frames; *log gets the log's lines.
  static void ViewInto(const std::string& args, const std::string& out, std::vector<nlohmann::json>* log,
                       const std::string& what = "") {
    Result r = Sh(View(args + " --out " + out + " --json-log " + out + ".jsonl"));
    ASSERT_EQ(r.rc, 0) << what << r.out;
    *log = ReadLog(out + ".jsonl");
    ASSERT_FALSE(log->empty()) << out << ".jsonl has no frames";
  }

  // The final frame of model tp with `flags` and `kernel` at width x height,
  // drawn by the GPU through EGL (--renderer gl: no EGL is a failure, not a
  // skip) into Dir("g" + tag + "_" + kernel) and by the CPU renderer into
  // Dir("c" + ...): both complete at the same level, the GPU's through
  // "gpu-triangles" with that kernel.
  struct GpuAndCpu {
    nlohmann::json gpu, cpu;       // the logs' last lines
    std::string gpu_exr, cpu_exr;  // the last frames
  };
  static void DrawOnGpuAndCpu(const std::string& tag, const std::string& flags, const std::string& kernel, int width,
                              int height, GpuAndCpu* out) {
    std::string gl = Dir("g" + tag + "_" + kernel), cpu = Dir("c" + tag + "_" + kernel);
    std::string common = "--headless --model tp " + flags + "--kernel " + kernel +
                         " --frames 1 --until-complete --depth 9 --width " + std::to_string(width) + " --height " +
                         std::to_string(height) + " --save-every 1000 --exr";
    std::vector<nlohmann::json> la, lb;
    ASSERT_NO_FATAL_FAILURE(ViewInto(common + " --renderer gl", gl, &la, "EGL must work here (Mesa surfaceless): "));
    ASSERT_NO_FATAL_FAILURE(ViewInto(common + " --renderer cpu", cpu, &lb));
    out->gpu = la.back();
    out->cpu = lb.back();
    EXPECT_EQ(out->gpu["path"], "gpu-triangles") << kernel;
    EXPECT_EQ(out->gpu["kernel"], kernel);
    EXPECT_TRUE(out->gpu["complete"].get<bool>()) << kernel;
    EXPECT_TRUE(out->cpu["complete"].get<bool>()) << kernel;
    EXPECT_EQ(out->gpu["level"], out->cpu["level"]) << kernel;
    out->gpu_exr = LastFrame(gl, la.size(), "exr");
    out->cpu_exr = LastFrame(cpu, lb.size(), "exr");
  }

  static fs::path dir_;
  static std::string address_;
  static int server_pid_;
};

fs::path LfviewTest::dir_;
std::string LfviewTest::address_;
int LfviewTest::server_pid_ = -1;

TEST_F(LfviewTest, HeadlessWritesFramesAndOneLogLinePerFrame) {
  for (const char* model : {"t2", "tp"}) {
    std::string out = Dir(std::string("hl_") + model), log = out + ".jsonl";
    Result r = Sh(View(std::string("--headless --model ") + model + " --frames 8 --out " + out + " --json-log " + log +
                    " --width 160 --height 120 --camera-path orbit"));
    ASSERT_EQ(r.rc, 0) << r.out;
    auto lines = ReadLog(log);
    ASSERT_EQ(lines.size(), 8u);
    for (size_t i = 0; i < lines.size(); ++i) {
      for (const char* k : {"frame", "t_ms", "levels_complete", "bytes_received", "depth", "kernel", "frame_ms"}) {
        ASSERT_TRUE(lines[i].contains(k)) << k;
      }
      EXPECT_EQ(lines[i]["frame"], i);
      // An SPP view is drawable from its first pencils, before level 0 is
      // complete, so frame 0 may have 0 levels; the count never goes down.
      EXPECT_GE(lines[i]["levels_complete"].get<int>(), 0);
      if (i > 0) {
        EXPECT_GE(lines[i]["levels_complete"].get<int>(), lines[i - 1]["levels_complete"].get<int>());
      }
      EXPECT_GT(lines[i]["bytes_received"].get<uint64_t>(), 0u);
      EXPECT_GT(lines[i]["frame_ms"].get<double>(), 0.0);
      std::string renderer = lines[i]["renderer"];
      EXPECT_TRUE(renderer == "gl-egl" || renderer == "cpu") << renderer;
      if (i > 0) { EXPECT_GE(lines[i]["t_ms"].get<double>(), lines[i - 1]["t_ms"].get<double>()); }
    }
    EXPECT_TRUE(fs::exists(out + "/frame_000000.png"));
    EXPECT_TRUE(fs::exists(out + "/frame_000007.png"));
    EXPECT_NE(r.out.find("8 frames"), std::string::npos) << r.out;
  }
}

TEST_F(LfviewTest, ExrAndCpuFallbackAgreeWithGl) {
  // The same deepest frame through EGL and through the forced CPU path.
  for (const char* model : {"t2", "tp"}) {
    std::string gl = Dir(std::string("gl_") + model), cpu = Dir(std::string("cpu_") + model);
    std::string common = std::string("--headless --model ") + model +
                         " --frames 1 --until-complete --depth 9 --width 200 --height 150 --save-every 1000";
    std::vector<nlohmann::json> la, lb;
    ASSERT_NO_FATAL_FAILURE(ViewInto(common, gl, &la));
    ASSERT_NO_FATAL_FAILURE(ViewInto(common + " --renderer cpu --exr", cpu, &lb));
    EXPECT_EQ(lb.back()["renderer"], "cpu");
    EXPECT_TRUE(lb.back()["complete"].get<bool>());
    std::string last_a = gl + "/frame_" + std::string(6 - std::to_string(la.size() - 1).size(), '0') +
                         std::to_string(la.size() - 1) + ".png";
    std::string last_b = cpu + "/frame_" + std::string(6 - std::to_string(lb.size() - 1).size(), '0') +
                         std::to_string(lb.size() - 1) + ".exr";
    EXPECT_GE(Psnr(last_a, last_b), 35.0) << model;
  }
}

TEST_F(LfviewTest, DecodeWorkerGivesTheSynchronousFinalFrame) {
  // The stream decoded on the view's worker (the default) and on the render
  // thread (--sync-decode): the last, fully streamed frame is the same image,
  // through EGL (SPP with depth correction, 2SP) and the CPU renderer. The
  // worker decodes facing pencils first and the network's order differs
  // run to run, so the models' insertion orders differ.
  for (const char* renderer : {"gl", "cpu"}) {
    for (const char* model : {"tp", "t2"}) {
      SCOPED_TRACE(std::string(renderer) + " " + model);
      std::string kernel = std::string(model) == "tp" ? " --kernel linear-large --depth-correction" : " --kernel linear";
      std::string common = std::string("--headless --model ") + model + " --renderer " + renderer + kernel +
                           " --frames 1 --until-complete --depth 9 --width 160 --height 120 --save-every 1000";
      std::string a = Dir(std::string("dw_async_") + renderer + model), b = Dir(std::string("dw_sync_") + renderer + model);
      std::vector<nlohmann::json> la, lb;
      ASSERT_NO_FATAL_FAILURE(ViewInto(common, a, &la));
      ASSERT_NO_FATAL_FAILURE(ViewInto(common + " --sync-decode", b, &lb));
      EXPECT_TRUE(la.back()["complete"].get<bool>());
      EXPECT_FALSE(la.back()["decoding"].get<bool>());
      EXPECT_TRUE(la.back().contains("update_ms"));
      for (const auto& l : lb) EXPECT_FALSE(l["decoding"].get<bool>()) << "a synchronous view never lags";
      auto c = lf::CompareImages(Load(LastFrame(a, la.size(), "png")), Load(LastFrame(b, lb.size(), "png")));
      ASSERT_TRUE(c.ok()) << c.status().ToString();
      EXPECT_TRUE(c->psnr_capped) << c->psnr_db << " dB: the final frames differ";
    }
  }
}

TEST_F(LfviewTest, SppKernelsDrawnByTheGpuMatchTheCpuRenderer) {
  // Each SPP kernel through EGL (--renderer gl: no EGL is a failure, not a
  // skip) must be drawn by the GPU ("gpu-triangles") and match the CPU
  // renderer's frame; linear-large must differ from constant (the kernel runs).
  std::map<std::string, std::string> gpu_frames;
  for (const char* kernel : {"constant", "linear-small", "linear-large"}) {
    GpuAndCpu f;
    ASSERT_NO_FATAL_FAILURE(DrawOnGpuAndCpu("k", "", kernel, 240, 180, &f));
    EXPECT_EQ(f.gpu["renderer"], "gl-egl") << kernel;
    EXPECT_EQ(f.cpu["path"], "cpu") << kernel;
    gpu_frames[kernel] = f.gpu_exr;
    // Measured 66-68 dB (llvmpipe): float vs double and GL's 8-bit filter
    // weights; a missing border or non-premultiplied upload costs far more.
    EXPECT_GE(Psnr(f.gpu_exr, f.cpu_exr), 45.0) << kernel;
  }
  // The linear kernels change the image (measured against constant at level
  // 2: linear-small 37.6 dB, linear-large 35.1 dB); a GPU path that ignored
  // the kernel would give identical frames.
  EXPECT_LT(Psnr(gpu_frames["constant"], gpu_frames["linear-large"]), 45.0);
  EXPECT_LT(Psnr(gpu_frames["constant"], gpu_frames["linear-small"]), 55.0);
}

TEST_F(LfviewTest, SppDepthCorrectionDrawnByTheGpuMatchesTheCpuRenderer) {
  // Depth correction (tp has depth maps: --plane depth is lfbuild's default)
  // for each kernel through EGL (--renderer gl: no EGL is a failure, not a
  // skip): the shader marches each pixel's ray through its pencil's depth map
  // ("gpu-triangles"), the CPU renderer marches triangle corners and
  // subdivides; the frames must agree to 40 dB at 640x480, and differ from the
  // frame without depth correction (the march runs).
  std::map<std::string, std::string> gpu_frames;
  for (const char* kernel : {"constant", "linear-small", "linear-large"}) {
    GpuAndCpu f;
    ASSERT_NO_FATAL_FAILURE(DrawOnGpuAndCpu("dc", "--depth-correction ", kernel, 640, 480, &f));
    EXPECT_TRUE(f.gpu["depth_correct"].get<bool>()) << kernel;
    EXPECT_TRUE(f.cpu["depth_correct"].get<bool>()) << kernel;
    gpu_frames[kernel] = f.gpu_exr;
    double p = Psnr(f.gpu_exr, f.cpu_exr);
    std::printf("GPU vs CPU, depth correction, %s: %.2f dB\n", kernel, p);
    EXPECT_GE(p, 40.0) << kernel;
  }
  std::string plain = Dir("gdc_off");
  Result c = Sh(View("--headless --model tp --kernel constant --frames 1 --until-complete --depth 9 --width 640 "
                     "--height 480 --save-every 1000 --exr --renderer gl --out " + plain + " --json-log " + plain +
                     ".jsonl"));
  ASSERT_EQ(c.rc, 0) << c.out;
  auto lc = ReadLog(plain + ".jsonl");
  ASSERT_FALSE(lc.empty());
  EXPECT_FALSE(lc.back()["depth_correct"].get<bool>());
  EXPECT_LT(Psnr(gpu_frames["constant"], LastFrame(plain, lc.size(), "exr")), 40.0);
}

TEST_F(LfviewTest, WindowUnderXvfbMatchesHeadless) {
  if (Sh("command -v xvfb-run").rc != 0) GTEST_SKIP() << "xvfb-run not installed";
  for (const char* model : {"t2", "tp"}) {
    std::string win = Dir(std::string("win_") + model), hl = Dir(std::string("hlw_") + model);
    std::string common = std::string("--model ") + model + " --frames 3 --depth 9 --width 320 --height 240 --save-every 1000";
    // Wait for the whole model first in both runs: headless by --until-complete,
    // the window by a first headless pass being done (the stream is fast).
    Result h = Sh(View("--headless --until-complete " + common + " --out " + hl + " --json-log " + hl + ".jsonl"));
    ASSERT_EQ(h.rc, 0) << h.out;
    Result w = Sh("xvfb-run -a -s '-screen 0 1280x720x24' " +
               View(common + " --frames 40 --out " + win + " --json-log " + win + ".jsonl"));
    ASSERT_EQ(w.rc, 0) << w.out;
    auto lw = ReadLog(win + ".jsonl");
    ASSERT_EQ(lw.size(), 40u);
    EXPECT_EQ(lw.back()["renderer"], "gl-window");
    ASSERT_TRUE(lw.back()["complete"].get<bool>()) << "stream not complete after 40 window frames";
    auto lh = ReadLog(hl + ".jsonl");
    std::string last_h = hl + "/frame_" + std::string(6 - std::to_string(lh.size() - 1).size(), '0') +
                         std::to_string(lh.size() - 1) + ".png";
    double p = Psnr(win + "/frame_000039.png", last_h);
    EXPECT_GE(p, 35.0) << model;
  }
}

TEST_F(LfviewTest, PsnrAgainstFinalRisesAsLevelsComplete) {
  for (auto [model, rate] : std::vector<std::pair<std::string, std::string>>{{"t2", "150000"}, {"tp", "600000"}}) {
    std::string out = Dir("prog_" + model), log = out + ".jsonl";
    // A simulated slow link (about a second per model): the levels complete
    // one after another; --depth 9 always draws the deepest level arrived.
    // In file order (--policy breadth-first), so the levels arrive one after
    // another whatever the server makes of the view. Decoded on the render
    // thread (--sync-decode), so that each level's frame shows that level
    // whatever the machine's load (the worker may still be decoding one level
    // when the next arrives; DecodeWorkerGivesTheSynchronousFinalFrame and
    // lfview_decode_test cover the worker).
    Result r = Sh(View("--headless --model " + model + " --policy breadth-first --frames 1 --until-complete --depth 9 --sync-decode "
                       "--simulate-bandwidth " +
                    rate + " --save-on-level "
                    "--save-every 100000 --width 200 --height 150 --out " + out + " --json-log " + log));
    ASSERT_EQ(r.rc, 0) << r.out;
    auto lines = ReadLog(log);
    ASSERT_FALSE(lines.empty());
    int levels = lines.back()["levels_complete"];
    ASSERT_EQ(levels, 3) << model;
    // levels_complete never decreases and visibly grows during the run.
    for (size_t i = 1; i < lines.size(); ++i) {
      EXPECT_GE(lines[i]["levels_complete"].get<int>(), lines[i - 1]["levels_complete"].get<int>());
    }
    EXPECT_LE(lines.front()["levels_complete"].get<int>(), 1);
    std::string final_frame = out + "/level_" + std::to_string(levels - 1) + ".png";
    ASSERT_TRUE(std::filesystem::exists(final_frame)) << final_frame;
    // A level that completed in the same frame as the next one has no frame of
    // its own (a loaded machine can draw that slowly); every level that was
    // drawn must be nearer the final frame than the one before, and at least
    // one level before the last must have been drawn.
    double prev = -1;
    int drawn = 0;
    for (int k = 0; k < levels - 1; ++k) {
      std::string f = out + "/level_" + std::to_string(k) + ".png";
      if (!std::filesystem::exists(f)) continue;
      ++drawn;
      double p = Psnr(f, final_frame);
      EXPECT_GT(p, prev) << model << " level " << k;
      EXPECT_LT(p, 60.0) << model << " level " << k << " should differ from the final frame";
      prev = p;
    }
    EXPECT_GE(drawn, 1) << model << ": no level before the last was drawn on its own";
  }
}

TEST_F(LfviewTest, ControllerFollowsSimulatedCostAndSettlesNearTarget) {
  // 2SP (the CPU renderer on one thread; --clock cpu so a busy shared machine
  // does not inflate the measure): factor 4, then 16 from frame 40, then 4
  // again from frame 80, at 30 frames/s (33.3 ms).
  std::string log = Dir("ctl.jsonl");
  // --timeout-ms: the frames spin about 5 s of this thread's CPU, more than lfview's
  // default 60 s of wall time when the thread gets a fraction of a loaded machine.
  Result r = Sh(View("--headless --model t2 --frames 120 --target-fps 30 --simulate-cost 4,16@40,4@80 "
                  "--clock cpu --threads 1 --timeout-ms 200000 --json-log " + log));
  ASSERT_EQ(r.rc, 0) << r.out;
  auto lines = ReadLog(log);
  ASSERT_EQ(lines.size(), 120u);
  auto phase = [&](int a, int b, std::vector<double>* ms, std::vector<double>* depth) {
    for (int i = a; i < b; ++i) {
      ms->push_back(lines[i]["frame_ms"]);
      depth->push_back(lines[i]["depth"]);
      EXPECT_DOUBLE_EQ(lines[i]["sim_factor"].get<double>(), (i >= 40 && i < 80) ? 16.0 : 4.0) << i;
    }
  };
  const double target = 1000.0 / 30;
  std::vector<double> m1, d1, m2, d2, m3, d3;
  phase(25, 40, &m1, &d1);
  phase(65, 80, &m2, &d2);
  phase(105, 120, &m3, &d3);
  EXPECT_NEAR(Median(m1), target, 0.2 * target);
  EXPECT_NEAR(Median(m2), target, 0.2 * target);
  EXPECT_NEAR(Median(m3), target, 0.2 * target);
  EXPECT_LT(Median(d2), Median(d1) - 0.5) << "raising the cost must lower the depth";
  EXPECT_GT(Median(d3), Median(d2) + 0.5) << "lowering it must raise the depth again";
}

TEST_F(LfviewTest, KernelAutoPicksDepthKernelAndDepthCorrectionByCost) {
  // --kernel auto: the controller picks depth x kernel x depth correction.
  // The CPU renderer on one thread with --clock cpu (a busy shared machine
  // does not inflate the measure), 160x120, target 5 frames/s (200 ms).
  // First the best configuration (linear-large + depth correction at level 2,
  // the deepest) is drawn alone and its frame time measured; the expensive
  // phase's cost factor is derived from it, so that there the best costs 2.5x
  // the target whatever this build's speed (about 5 ms optimised, 5-8x that
  // under ASan): at factor 1 the best fits (a few % of the target) and is
  // drawn; at factor F it does not and a configuration of lower expected
  // quality is chosen; back at 1, the best again.
  // --sync-decode: every frame draws what has arrived (under ASan the decode
  // worker can take longer than the first phase's cheap frames).
  const std::string common = " --headless --model tp --renderer cpu --threads 1 --clock cpu --width 160 --height 120 "
                             "--target-fps 5 --sync-decode";
  std::string best_log = Dir("auto_best.jsonl");
  Result m = Sh(View(common + " --kernel linear-large --depth-correction --depth 2 --frames 12 --until-complete "
                     "--json-log " + best_log));
  ASSERT_EQ(m.rc, 0) << m.out;
  auto best_lines = ReadLog(best_log);
  std::vector<double> best_frames;  // the frames of the whole model (the first frame sets the renderer up)
  for (size_t i = 1; i < best_lines.size(); ++i) {
    ASSERT_TRUE(best_lines[i]["depth_correct"].get<bool>()) << best_lines[i].dump();
    if (best_lines[i]["complete"].get<bool>() && best_lines[i]["level"].get<int>() == 2) {
      best_frames.push_back(best_lines[i]["frame_ms"]);
    }
  }
  ASSERT_GE(best_frames.size(), 4u) << "too few frames of the whole model at level 2 in " << best_log;
  const double target_ms = 200.0, best_ms = Median(best_frames);
  ASSERT_GT(best_ms, 0.0);
  ASSERT_LT(best_ms, 0.25 * target_ms) << "the best configuration must fit the target at factor 1 with room";
  const double factor = std::min(1000.0, 2.5 * target_ms / best_ms);
  char schedule[64];
  std::snprintf(schedule, sizeof schedule, "1,%.3f@20,1@44", factor);
  std::printf("best configuration %.2f ms a frame; --simulate-cost %s\n", best_ms, schedule);

  std::string log = Dir("auto.jsonl");
  // The expensive phase spins about 10 s of this thread's CPU: on a loaded machine that is
  // more wall time than lfview's default 60 s --timeout-ms.
  Result r = Sh(View(common + " --kernel auto --frames 64 --simulate-cost " + schedule +
                     " --timeout-ms 200000 --json-log " + log));
  ASSERT_EQ(r.rc, 0) << r.out;
  auto lines = ReadLog(log);
  ASSERT_EQ(lines.size(), 64u);
  auto quality = [](const nlohmann::json& j) {
    std::string k = j["kernel"];
    return j["depth"].get<double>() + (k == "linear-large" ? 1.0 : k == "linear-small" ? 0.5 : 0.0) +
           (j["depth_correct"].get<bool>() ? 1.0 : 0.0);
  };
  auto is_best = [](const nlohmann::json& j) {
    return j["kernel"] == "linear-large" && j["depth_correct"].get<bool>() && j["depth"].get<double>() == 2.0;
  };
  EXPECT_EQ(lines[0]["kernel"], "constant");  // the first frame is the cheapest configuration
  EXPECT_FALSE(lines[0]["depth_correct"].get<bool>());
  EXPECT_EQ(lines[0]["depth"].get<double>(), 0.0);
  // Each phase leaves the controller a dozen frames or more to settle.
  for (int i = 16; i < 20; ++i) EXPECT_TRUE(is_best(lines[i])) << lines[i].dump();
  std::vector<double> expensive;
  for (int i = 39; i < 44; ++i) {
    EXPECT_NEAR(lines[i]["sim_factor"].get<double>(), factor, 1e-3);
    EXPECT_LE(quality(lines[i]), 4.0 - 0.5) << lines[i].dump();
    expensive.push_back(lines[i]["frame_ms"]);
  }
  // ... and what it draws there is near the target, not the best's 2.5x.
  EXPECT_LE(Median(expensive), 1.5 * target_ms);
  for (int i = 60; i < 64; ++i) EXPECT_TRUE(is_best(lines[i])) << lines[i].dump();
}

TEST_F(LfviewTest, ServerGone) {
  // A port nobody listens on: bind-and-close to find one.
  Result r = Sh(std::string(LFVIEW_BIN) + " --headless --connect 127.0.0.1:1 --model t2 --frames 2");
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("cannot reach lfserve at 127.0.0.1:1"), std::string::npos) << r.out;
}

TEST_F(LfviewTest, UnknownModelNamesTheCatalog) {
  Result r = Sh(View("--headless --model nope --frames 2"));
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("unknown model 'nope'"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("t2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("tp"), std::string::npos) << r.out;
}

TEST_F(LfviewTest, BadFlagsAreRefused) {
  struct Case { std::string args, message; };
  std::vector<Case> cases = {
      {"--headless --model t2 --simulate-cost 0.5", "--simulate-cost: item '0.5': factor must be a number in [1, 1000]"},
      {"--headless --model t2 --kernel cubic", "kernel 'cubic' is not a 2SP kernel (constant, linear)"},
      {"--headless --model tp --kernel linear", "kernel 'linear' is not an SPP kernel"},
      {"--headless --frames 2", "--model is required with --headless"},
      {"--headless --model t2 --target-fps 0", "--target-fps must be in (0, 10000]"},
      {"--headless --model t2 --distance 0.5", "--distance must be > 1"},
  };
  for (const auto& c : cases) {
    Result r = Sh(View(c.args));
    EXPECT_NE(r.rc, 0) << c.args;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.args << "\n" << r.out;
  }
  Result bad = Sh(std::string(LFVIEW_BIN) + " --headless --connect nowhere --model t2");
  EXPECT_EQ(bad.rc, 1);
  EXPECT_NE(bad.out.find("--connect: expected HOST:PORT, got 'nowhere'"), std::string::npos) << bad.out;
  Result help = Sh(std::string(LFVIEW_BIN) + " --help");
  EXPECT_EQ(help.rc, 0);
  EXPECT_NE(help.out.find("--simulate-cost"), std::string::npos);
}

TEST_F(LfviewTest, ConnectionCutMidStreamResumesToTheSameImage) {
  // The client cuts its connection after every 40 chunks (the SPP model has
  // 320); the library resumes and the final frame equals an uncut run's.
  std::string cut = Dir("cut"), ref = Dir("ref");
  std::string common = " --headless --model tp --frames 1 --until-complete --depth 9 --width 200 --height 150 "
                       "--save-every 100000";
  Result a = Sh(View(common + " --debug-drop-after-chunks 40 --out " + cut + " --json-log " + cut + ".jsonl"));
  ASSERT_EQ(a.rc, 0) << a.out;
  Result b = Sh(View(common + " --out " + ref + " --json-log " + ref + ".jsonl"));
  ASSERT_EQ(b.rc, 0) << b.out;
  auto la = ReadLog(cut + ".jsonl"), lb = ReadLog(ref + ".jsonl");
  ASSERT_TRUE(la.back()["complete"].get<bool>());
  EXPECT_EQ(la.back()["bytes_received"], lb.back()["bytes_received"]) << "a resumed stream re-sent chunks";
  auto name = [](const std::string& d, size_t n) {
    std::string s = std::to_string(n - 1);
    return d + "/frame_" + std::string(6 - s.size(), '0') + s + ".png";
  };
  // Chunks may be decoded in another order after a resume (another atlas
  // layout), so allow float-level differences, far above visible ones.
  EXPECT_GE(Psnr(name(cut, la.size()), name(ref, lb.size())), 60.0);
}

TEST_F(LfviewTest, StopsCleanlyWhileStreaming) {
  // Exit after one frame while the stream keeps being cut (every 5 chunks):
  // the viewer must stop its client and leave, not hang. (In a window this is
  // the path of closing it while streaming.)
  Result r = Sh("timeout 30 " + View("--headless --model tp --frames 1 --debug-drop-after-chunks 5 --json-log " +
                                  Dir("stop.jsonl")));
  EXPECT_EQ(r.rc, 0) << r.out;
  auto lines = ReadLog(Dir("stop.jsonl"));
  ASSERT_EQ(lines.size(), 1u);
}

// Distinct 8-bit colours of a PNG (1: a uniform image).
size_t DistinctColours(const std::string& png) {
  lf::Image img = Load(png);
  std::vector<uint32_t> c;
  for (size_t i = 0; i < img.pixel_count(); ++i) {
    c.push_back(uint32_t{lf::LinearToSrgb8(img.rgb[3 * i])} | uint32_t{lf::LinearToSrgb8(img.rgb[3 * i + 1])} << 8 |
                uint32_t{lf::LinearToSrgb8(img.rgb[3 * i + 2])} << 16);
  }
  std::sort(c.begin(), c.end());
  return std::unique(c.begin(), c.end()) - c.begin();
}

glm::dvec3 Vec(const nlohmann::json& a) { return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()}; }

TEST_F(LfviewTest, CameraTraceIsReplayedLoggedRecordedAndSaved) {
  // The eye swings from +z to +x and closer between 600 and 1400 ms, the target
  // rises, the fov widens; 1.8 s of frames.
  std::string trace = Dir("swing.trace.jsonl");
  {
    std::ofstream t(trace);
    t << R"({"t_ms": 0, "eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 40})" "\n"
      << R"({"t_ms": 600, "eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 40})" "\n"
      << R"({"t_ms": 1400, "eye": [2, 0.5, 0], "target": [0, 0.2, 0], "up": [0, 1, 0], "fov_deg": 55})" "\n";
  }
  auto expect = lf::view::CameraTrace::Load(trace);
  ASSERT_TRUE(expect.ok()) << expect.status().ToString();
  std::string out = Dir("traced"), log = out + ".jsonl", rec = Dir("traced.rec.jsonl");
  Result r = Sh(View("--headless --model tp --camera-trace " + trace + " --duration-ms 1800 --target-fps 20 "
                     "--width 96 --height 72 --save-frames --out " + out + " --json-log " + log +
                     " --record-camera " + rec));
  ASSERT_EQ(r.rc, 0) << r.out;
  auto lines = ReadLog(log);
  ASSERT_GE(lines.size(), 3u);
  bool moved = false;
  for (size_t i = 0; i < lines.size(); ++i) {
    const auto& l = lines[i];
    for (const char* k : {"eye", "target", "up", "fov_deg", "width", "height", "policy", "image", "t_ms"}) {
      ASSERT_TRUE(l.contains(k)) << k << " in line " << i;
    }
    double t = l["t_ms"];
    lf::view::CameraPose want = expect->At(t);
    glm::dvec3 eye = Vec(l["eye"]), target = Vec(l["target"]), up = Vec(l["up"]);
    // t_ms is logged to 0.01 ms; the eye moves < 0.005 units per ms.
    EXPECT_LT(glm::length(eye - want.eye), 1e-3) << "line " << i << " t " << t;
    EXPECT_LT(glm::length(target - want.target), 1e-3) << "line " << i;
    EXPECT_LT(glm::length(up - want.up), 1e-3) << "line " << i;
    EXPECT_NEAR(l["fov_deg"].get<double>(), want.fov_deg, 1e-3) << "line " << i;
    EXPECT_NEAR(glm::length(up), 1.0, 1e-9);
    EXPECT_NEAR(glm::dot(up, glm::normalize(target - eye)), 0.0, 1e-9);
    if (t > 1400) moved = true;
    EXPECT_EQ(l["width"], 96);
    EXPECT_EQ(l["height"], 72);
    EXPECT_EQ(l["policy"], "view");
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06zu.png", i);
    EXPECT_EQ(l["image"], name);
    EXPECT_TRUE(fs::exists(out + "/" + std::string(name))) << name;
    // Paced at 20 frames/s, within --duration-ms.
    EXPECT_LT(t, 1800.0);
    if (i > 0) { EXPECT_GE(t - lines[i - 1]["t_ms"].get<double>(), 48.0) << "line " << i; }
  }
  EXPECT_TRUE(moved) << "no frame after the trace's last key";
  EXPECT_GE(lines.back()["t_ms"].get<double>(), 1800.0 - 50.0);
  // The last frames look from the trace's last pose, held.
  EXPECT_LT(glm::length(Vec(lines.back()["eye"]) - glm::dvec3(2, 0.5, 0)), 1e-9);
  // The record is a trace of the cameras drawn: one pose per change, so as many
  // poses as runs of equal cameras in the log.
  size_t changes = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    bool same = i > 0 && lines[i]["eye"] == lines[i - 1]["eye"] && lines[i]["target"] == lines[i - 1]["target"] &&
                lines[i]["up"] == lines[i - 1]["up"] && lines[i]["fov_deg"] == lines[i - 1]["fov_deg"];
    changes += !same;
  }
  auto recorded = lf::view::CameraTrace::Load(rec);
  ASSERT_TRUE(recorded.ok()) << recorded.status().ToString();
  EXPECT_EQ(recorded->keys().size(), changes);
  EXPECT_LT(recorded->keys().size(), lines.size());  // the held last pose is not repeated
  for (const auto& k : recorded->keys()) {
    lf::view::CameraPose want = expect->At(k.t_ms);
    EXPECT_LT(glm::length(k.eye - want.eye), 1e-9) << k.t_ms;
    EXPECT_NEAR(k.fov_deg, want.fov_deg, 1e-9) << k.t_ms;
  }
}

TEST_F(LfviewTest, WholeFilePolicyShowsOnlyTheBackgroundUntilComplete) {
  // A simulated slow link (about half a second for t2), frames paced at 30/s.
  std::string out = Dir("whole"), log = out + ".jsonl";
  Result r = Sh(View("--headless --model t2 --policy whole-file --frames 1 --until-complete --realtime "
                     "--target-fps 30 --simulate-bandwidth 300000 --width 80 --height 60 --save-frames --out " + out +
                     " --json-log " + log));
  ASSERT_EQ(r.rc, 0) << r.out;
  auto lines = ReadLog(log);
  ASSERT_GE(lines.size(), 4u) << "the stream completed before a background frame was drawn";
  int final_levels = lines.back()["levels_complete"];
  ASSERT_EQ(final_levels, 3);
  size_t background = 0, model = 0;
  for (const auto& l : lines) {
    EXPECT_EQ(l["policy"], "whole-file");
    std::string png = out + "/" + l["image"].get<std::string>();
    if (l["path"] == "background") {
      ++background;
      EXPECT_FALSE(l["complete"].get<bool>());
      EXPECT_EQ(l["level"], -1);
      EXPECT_EQ(DistinctColours(png), 1u) << png << " is not the background alone";
    } else {
      ++model;
      // The model is drawn only once the whole stream is here.
      EXPECT_TRUE(l["complete"].get<bool>()) << l.dump();
      EXPECT_EQ(l["levels_complete"], final_levels) << l.dump();
      EXPECT_GT(DistinctColours(png), 10u) << png;
    }
  }
  EXPECT_GE(background, 3u);
  EXPECT_EQ(model, 1u);
  // Some background frames came while levels were still missing (the test could fail).
  EXPECT_LT(lines.front()["levels_complete"].get<int>(), final_levels);
}

TEST_F(LfviewTest, PoliciesAreLoggedAndBadTracesRefused) {
  std::string log = Dir("bf.jsonl");
  Result r = Sh(View("--headless --model tp --policy breadth-first --frames 2 --width 64 --height 48 --json-log " + log));
  ASSERT_EQ(r.rc, 0) << r.out;
  auto lines = ReadLog(log);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0]["policy"], "breadth-first");
  EXPECT_NE(lines[0]["path"], "background");
  // Bad traces are refused before connecting, naming the file and the line.
  std::string bad = Dir("bad.trace.jsonl");
  {
    std::ofstream t(bad);
    t << R"({"t_ms": 0, "eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 40})" "\n"
      << R"({"t_ms": 10, "eye": [0, 0, 3], "target": [0, 0, 3], "up": [0, 1, 0], "fov_deg": 40})" "\n";
  }
  Result b = Sh(View("--headless --model tp --frames 2 --camera-trace " + bad));
  EXPECT_EQ(b.rc, 1) << b.out;
  EXPECT_NE(b.out.find(bad + ":2:"), std::string::npos) << b.out;
  EXPECT_NE(b.out.find("same point"), std::string::npos) << b.out;
  Result p = Sh(View("--headless --model tp --policy nearest"));
  EXPECT_NE(p.rc, 0);
  EXPECT_NE(p.out.find("--policy"), std::string::npos) << p.out;
  Result sf = Sh(View("--headless --model tp --save-frames"));
  EXPECT_EQ(sf.rc, 1);
  EXPECT_NE(sf.out.find("--save-frames needs --out"), std::string::npos) << sf.out;
}

TEST_F(LfviewTest, WindowReplaysATraceAndRecordsIt) {
  if (Sh("command -v xvfb-run").rc != 0) GTEST_SKIP() << "xvfb-run not installed";
  std::string trace = Dir("win.trace.jsonl");
  {
    std::ofstream t(trace);
    t << R"({"t_ms": 0, "eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 40})" "\n"
      << R"({"t_ms": 500, "eye": [2, 1, 2], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 50})" "\n";
  }
  auto expect = lf::view::CameraTrace::Load(trace);
  ASSERT_TRUE(expect.ok());
  std::string out = Dir("wintrace"), log = out + ".jsonl", rec = Dir("wintrace.rec.jsonl");
  Result w = Sh("xvfb-run -a -s '-screen 0 1280x720x24' " +
                View("--model tp --width 160 --height 120 --camera-trace " + trace + " --frames 5 --target-fps 20 "
                     "--record-camera " + rec + " --save-frames --out " + out + " --json-log " + log));
  ASSERT_EQ(w.rc, 0) << w.out;
  auto lines = ReadLog(log);
  ASSERT_GE(lines.size(), 3u);
  for (const auto& l : lines) {
    EXPECT_EQ(l["renderer"], "gl-window");
    lf::view::CameraPose want = expect->At(l["t_ms"].get<double>());
    EXPECT_LT(glm::length(Vec(l["eye"]) - want.eye), 1e-3) << l.dump();
    EXPECT_TRUE(fs::exists(out + "/" + l["image"].get<std::string>()));
  }
  auto recorded = lf::view::CameraTrace::Load(rec);
  ASSERT_TRUE(recorded.ok()) << recorded.status().ToString();
  for (const auto& k : recorded->keys()) {
    EXPECT_LT(glm::length(k.eye - expect->At(k.t_ms).eye), 1e-9) << k.t_ms;
  }
}

}  // namespace
