// The viewer's non-GL pieces: cost schedules, camera control, font, JSON log.
#include <cmath>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/lfview/bitmap_font.h"
#include "client/lfview/frame_log.h"
#include "client/lfview/orbit_camera.h"
#include "client/lfview/sim_cost.h"

namespace lf::view {
namespace {

TEST(CostSchedule, ParsesSchedules) {
  auto s = CostSchedule::Parse("2,8@60,3.5@120");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->FactorAt(0), 2.0);
  EXPECT_EQ(s->FactorAt(59), 2.0);
  EXPECT_EQ(s->FactorAt(60), 8.0);
  EXPECT_EQ(s->FactorAt(119), 8.0);
  EXPECT_EQ(s->FactorAt(100000), 3.5);
  auto late = CostSchedule::Parse("4@10");
  ASSERT_TRUE(late.ok());
  EXPECT_EQ(late->FactorAt(9), 1.0);
  EXPECT_EQ(late->FactorAt(10), 4.0);
  EXPECT_EQ(CostSchedule().FactorAt(5), 1.0);
}

TEST(CostSchedule, RejectsBadItems) {
  auto expect = [](const std::string& text, const std::string& message) {
    auto s = CostSchedule::Parse(text);
    ASSERT_FALSE(s.ok()) << text;
    EXPECT_EQ(s.status().code(), Status::Code::kInvalidArgument);
    EXPECT_EQ(s.status().message(), message) << text;
  };
  expect("", "--simulate-cost: empty schedule");
  expect("0.5", "--simulate-cost: item '0.5': factor must be a number in [1, 1000]");
  expect("nan", "--simulate-cost: item 'nan': factor must be a number in [1, 1000]");
  expect("inf", "--simulate-cost: item 'inf': factor must be a number in [1, 1000]");
  expect("1e9", "--simulate-cost: item '1e9': factor must be a number in [1, 1000]");
  expect("2,x@3", "--simulate-cost: item 'x@3': factor must be a number in [1, 1000]");
  expect("2,3@-1", "--simulate-cost: item '3@-1': frame must be an integer >= 0");
  expect("2,3@", "--simulate-cost: item '3@': frame must be an integer >= 0");
  expect("2,3@10,4@10", "--simulate-cost: item '4@10': frames must increase");
  expect("2,3@0", "--simulate-cost: item '3@0': frames must increase");
}

TEST(BusyWait, WaitsAtLeastTheTime) {
  double t0 = NowMs();
  BusyWaitUntil(t0, 2.0);
  EXPECT_GE(NowMs() - t0, 2.0);
  double t1 = NowMs();
  BusyWaitUntil(t1 - 100.0, 1.0);  // already past
  EXPECT_LT(NowMs() - t1, 50.0);
}

TEST(OrbitCamera, DefaultLooksAtOriginFromOutside) {
  OrbitCamera o;
  Camera c = o.ToCamera(640, 480);
  EXPECT_NEAR(glm::length(c.eye), 3.0, 1e-12);
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  o.yaw_deg = 0;
  o.pitch_deg = 0;
  EXPECT_NEAR(o.Eye().z, 3.0, 1e-12);
  o.pitch_deg = 89;
  EXPECT_GT(o.Eye().y, 2.99);
}

TEST(OrbitCamera, ClampsAndRepairs) {
  OrbitCamera o;
  o.Zoom(1000);  // far in
  EXPECT_EQ(o.distance, OrbitCamera::kMinDistance);
  o.Zoom(-1000);
  EXPECT_EQ(o.distance, OrbitCamera::kMaxDistance);
  o.Orbit(0, 1e6);
  EXPECT_EQ(o.pitch_deg, OrbitCamera::kMaxPitch);
  o.Orbit(0, -1e6);
  EXPECT_EQ(o.pitch_deg, -OrbitCamera::kMaxPitch);
  o.yaw_deg = NAN;
  o.distance = INFINITY;
  o.target = glm::dvec3(NAN, 5, 0);
  o.Normalize();
  EXPECT_TRUE(std::isfinite(o.yaw_deg));
  EXPECT_LE(o.distance, OrbitCamera::kMaxDistance);
  EXPECT_EQ(o.target.x, 0.0);
  EXPECT_NEAR(glm::length(o.target), 0.9, 1e-12);  // pulled back inside the sphere
}

TEST(OrbitCamera, PanMovesTargetAcrossTheView) {
  OrbitCamera o;
  o.yaw_deg = 0;
  o.pitch_deg = 0;
  o.Pan(100, 0, 500);  // drag right: the target moves left (-x seen from +z)
  EXPECT_LT(o.target.x, 0.0);
  EXPECT_NEAR(o.target.y, 0.0, 1e-12);
  OrbitCamera p;
  p.Pan(5, 5, 0);  // zero height: ignored
  EXPECT_EQ(p.target, glm::dvec3(0));
}

TEST(CameraPath, ParseAndOrbit) {
  EXPECT_TRUE(ParseCameraPath("orbit").ok());
  EXPECT_TRUE(ParseCameraPath("fixed").ok());
  auto bad = ParseCameraPath("spiral");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(), "--camera-path: unknown path 'spiral' (fixed or orbit)");
  OrbitCamera s;
  EXPECT_EQ(CameraOnPath(CameraPath::kFixed, s, 50, 100).yaw_deg, s.yaw_deg);
  OrbitCamera mid = CameraOnPath(CameraPath::kOrbit, s, 50, 100);
  EXPECT_NEAR(std::fmod(mid.yaw_deg - s.yaw_deg + 720.0, 360.0), 180.0, 1e-9);
  EXPECT_NEAR(mid.distance, s.distance, 1e-12);
}

TEST(BitmapFont, GlyphsAndMask) {
  EXPECT_TRUE(HasGlyph('A'));
  EXPECT_TRUE(HasGlyph('a'));  // drawn as 'A'
  EXPECT_EQ(GlyphRows('a'), GlyphRows('A'));
  EXPECT_FALSE(HasGlyph('~'));
  EXPECT_EQ(GlyphRows('~'), GlyphRows('?'));
  for (char c = '0'; c <= '9'; ++c) EXPECT_TRUE(HasGlyph(c)) << c;
  for (char c = 'A'; c <= 'Z'; ++c) EXPECT_TRUE(HasGlyph(c)) << c;
  // Every glyph but space has ink, and none uses bits beyond 5 columns.
  for (char c = '!'; c <= 'Z'; ++c) {
    if (!HasGlyph(c)) continue;
    int ink = 0;
    for (int r = 0; r < kGlyphHeight; ++r) {
      EXPECT_EQ(GlyphRows(c)[r] & ~0x1F, 0) << c;
      ink += GlyphRows(c)[r] != 0;
    }
    EXPECT_GT(ink, 0) << c;
  }

  TextMask empty = RasterizeText({});
  EXPECT_EQ(empty.width, 0);
  TextMask m = RasterizeText({"I", "--"}, 1, 0);
  EXPECT_EQ(m.width, 2 * kGlyphAdvance);
  EXPECT_EQ(m.height, 2 * kLineAdvance);
  // 'I' top row is 0x0E: columns 1..3 inked, row 1 of the line (one blank row above).
  EXPECT_EQ(m.alpha[1 * m.width + 0], 0);
  EXPECT_EQ(m.alpha[1 * m.width + 1], 255);
  EXPECT_EQ(m.alpha[1 * m.width + 3], 255);
  EXPECT_EQ(m.alpha[1 * m.width + 4], 0);
  TextMask big = RasterizeText({"I"}, 3, 2);
  EXPECT_EQ(big.width, kGlyphAdvance * 3 + 4);
  EXPECT_EQ(big.alpha[(2 + 3) * big.width + 2 + 3], 255);
}

TEST(FrameLog, OneJsonLinePerFrameWithTheContractKeys) {
  std::string path = ::testing::TempDir() + "/lfview_log_test.jsonl";
  {
    FrameLog log;
    ASSERT_TRUE(log.Open(path).ok());
    FrameRecord r;
    r.frame = 0;
    r.t_ms = 12.345;
    r.levels_complete = 2;
    r.bytes_received = 1234;
    r.depth = 1.5;
    r.kernel = "constant";
    r.frame_ms = 7.25;
    r.update_ms = 0.5;
    r.decoding = true;
    r.renderer = "gl-egl";
    r.path = "gpu-triangles";
    ASSERT_TRUE(log.Write(r).ok());
    r.frame = 1;
    r.ms_per_unit = NAN;  // written as null, the line stays valid JSON
    ASSERT_TRUE(log.Write(r).ok());
    ASSERT_TRUE(log.Close().ok());
  }
  std::ifstream in(path);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    auto j = nlohmann::json::parse(line);
    for (const char* k : {"frame", "t_ms", "levels_complete", "bytes_received", "depth", "kernel", "frame_ms"}) {
      EXPECT_TRUE(j.contains(k)) << k;
    }
    EXPECT_EQ(j["frame"], n);
    EXPECT_EQ(j["bytes_received"], 1234);
    EXPECT_EQ(j["kernel"], "constant");
    EXPECT_EQ(j["renderer"], "gl-egl");
    EXPECT_EQ(j["path"], "gpu-triangles");
    EXPECT_EQ(j["update_ms"], 0.5);
    EXPECT_EQ(j["decoding"], true);
    if (n == 1) { EXPECT_TRUE(j["ms_per_unit"].is_null()); }
    ++n;
  }
  EXPECT_EQ(n, 2);
  FrameLog bad;
  Status s = bad.Open("/nonexistent-dir/x.jsonl");
  EXPECT_EQ(s.code(), Status::Code::kIOError);
  EXPECT_NE(s.message().find("/nonexistent-dir/x.jsonl"), std::string::npos);
}

}  // namespace
}  // namespace lf::view
