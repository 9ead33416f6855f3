// Camera traces (parser, interpolation, the shipped generators), the
// view-update limiter and the frame log's camera keys.
#include <cmath>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/lfview/camera_trace.h"
#include "client/lfview/camera_trace_gen.h"
#include "client/lfview/frame_log.h"
#include "client/lfview/view_policy.h"

namespace lf::view {
namespace {

const char* kLine0 = R"({"t_ms": 0, "eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 40})";
const char* kLine1 = R"({"t_ms": 1000, "eye": [3, 0, 0], "target": [0, 0.5, 0], "up": [0, 1, 0], "fov_deg": 60})";

std::string Two() { return std::string(kLine0) + "\n" + kLine1 + "\n"; }

// The error of parsing `text` (expects a failure naming the file and line).
std::string ErrorOf(const std::string& text) {
  auto t = CameraTrace::Parse(text, "trace.jsonl");
  EXPECT_FALSE(t.ok()) << text;
  if (t.ok()) return "";
  EXPECT_EQ(t.status().code(), Status::Code::kInvalidArgument);
  return t.status().message();
}

void ExpectNear3(const glm::dvec3& a, const glm::dvec3& b, double tol) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

TEST(CameraTraceParse, GoodTraceWithExtraKeysAndBlankLines) {
  std::string text = std::string(kLine0) + "\n\n" +
                     R"({"t_ms": 500, "eye": [1, 2, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 45, "frame": 7})" +
                     "\n" + kLine1;  // last line without a newline
  auto t = CameraTrace::Parse(text, "good.jsonl");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(t->keys().size(), 3u);
  EXPECT_EQ(t->keys()[1].t_ms, 500);
  EXPECT_EQ(t->keys()[1].eye, glm::dvec3(1, 2, 3));
  EXPECT_EQ(t->keys()[2].fov_deg, 60);
  EXPECT_EQ(t->duration_ms(), 1000);
}

TEST(CameraTraceParse, BadInputsNameTheFileLineAndProblem) {
  struct Case {
    std::string text, want_line, want_why;
  };
  std::string l0 = std::string(kLine0) + "\n";
  std::vector<Case> cases = {
      {"", "trace.jsonl", "no pose"},
      {"\n  \n", "trace.jsonl", "no pose"},
      {l0 + R"({"t_ms": 10, "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":2:", "missing key \"eye\""},
      {R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0]})", ":1:", "missing key \"fov_deg\""},
      {R"({"eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":1:", "missing key \"t_ms\""},
      {R"({"t_ms": "0", "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":1:", "must be a number"},
      {R"({"t_ms": 0, "eye": [0,"a",3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":1:", "3 numbers"},
      {R"({"t_ms": 0, "eye": [0,0], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":1:", "3 numbers"},
      {R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": true})", ":1:", "must be a number"},
      {R"({"t_ms": 0, "eye": [0,0,NaN], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":1:", "not valid JSON"},
      {R"({"t_ms": 0, "eye": [0,0,1e999], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":1:", "not valid JSON"},
      {l0 + R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":2:", "ascending"},
      {l0 + R"({"t_ms": 100, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})" + "\n" +
           R"({"t_ms": 50, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})",
       ":3:", "ascending"},
      {l0 + R"({"t_ms": 10, "eye": [0,0,3], "target": [0,0,0], "up": [0,1)", ":2:", "truncated line"},
      {R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,0,0], "fov_deg": 40})", ":1:", "zero length"},
      {R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,3], "up": [0,1,0], "fov_deg": 40})", ":1:", "same point"},
      {R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,0,2], "fov_deg": 40})", ":1:", "parallel"},
      {R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 180})", ":1:", "(0, 180)"},
      {R"({"t_ms": -1, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})", ":1:", ">= 0"},
      {"[1, 2, 3]", ":1:", "expected a JSON object"},
      {l0 + "garbage", ":2:", "not valid JSON"},
      {l0 + std::string(CameraTrace::kMaxLineBytes + 1, ' '), ":2:", "more than"},
  };
  for (const auto& c : cases) {
    std::string e = ErrorOf(c.text);
    EXPECT_NE(e.find("trace.jsonl" + (c.want_line == "trace.jsonl" ? std::string() : c.want_line)),
              std::string::npos)
        << e << " | " << c.text.substr(0, 120);
    EXPECT_NE(e.find(c.want_why), std::string::npos) << e << " | " << c.text.substr(0, 120);
  }
}

TEST(CameraTraceParse, LoadNamesAMissingFile) {
  auto t = CameraTrace::Load("/nonexistent-dir/trace.jsonl");
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.status().code(), Status::Code::kIOError);
  EXPECT_NE(t.status().message().find("/nonexistent-dir/trace.jsonl"), std::string::npos);
}

TEST(CameraTraceAt, ExactAtKeysLinearBetweenClampedOutside) {
  auto t = CameraTrace::Parse(Two(), "two");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  const CameraPose& k0 = t->keys()[0];
  const CameraPose& k1 = t->keys()[1];
  CameraPose a = t->At(0);
  EXPECT_EQ(a.eye, k0.eye);
  EXPECT_EQ(a.target, k0.target);
  EXPECT_EQ(a.fov_deg, k0.fov_deg);
  ExpectNear3(a.up, {0, 1, 0}, 1e-15);
  CameraPose b = t->At(1000);
  EXPECT_EQ(b.eye, k1.eye);
  EXPECT_EQ(b.target, k1.target);
  EXPECT_EQ(b.fov_deg, 60);
  // Midway: linear in eye, target and fov.
  CameraPose m = t->At(500);
  ExpectNear3(m.eye, {1.5, 0, 1.5}, 1e-12);
  ExpectNear3(m.target, {0, 0.25, 0}, 1e-12);
  EXPECT_NEAR(m.fov_deg, 50, 1e-12);
  EXPECT_EQ(m.t_ms, 500);
  CameraPose q = t->At(250);
  ExpectNear3(q.eye, {0.75, 0, 2.25}, 1e-12);
  // Up: unit length and perpendicular to the view direction.
  for (double s : {0.0, 137.0, 500.0, 999.0, 1000.0}) {
    CameraPose p = t->At(s);
    EXPECT_NEAR(glm::length(p.up), 1.0, 1e-12) << s;
    EXPECT_NEAR(glm::dot(p.up, glm::normalize(p.target - p.eye)), 0.0, 1e-12) << s;
    EXPECT_GT(p.up.y, 0.9) << s;
  }
  // Outside the trace: the first pose before, the last after.
  CameraPose before = t->At(-50), after = t->At(1e9);
  EXPECT_EQ(before.eye, k0.eye);
  EXPECT_EQ(before.fov_deg, 40);
  EXPECT_EQ(after.eye, k1.eye);
  EXPECT_EQ(after.target, k1.target);
  EXPECT_EQ(after.fov_deg, 60);
}

TEST(CameraTraceAt, UpIsInterpolatedThenReorthonormalised) {
  // Up turns from +y to +x while the camera looks down -z.
  std::string text =
      R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,0], "fov_deg": 40})"
      "\n"
      R"({"t_ms": 100, "eye": [0,0,3], "target": [0,0,0], "up": [1,0,0], "fov_deg": 40})";
  auto t = CameraTrace::Parse(text, "roll");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ExpectNear3(t->At(50).up, glm::normalize(glm::dvec3(1, 1, 0)), 1e-12);
  // A key whose up is not perpendicular comes out perpendicular.
  auto tilted = CameraTrace::Parse(R"({"t_ms": 0, "eye": [0,0,3], "target": [0,0,0], "up": [0,1,1], "fov_deg": 40})",
                                   "tilted");
  ASSERT_TRUE(tilted.ok());
  ExpectNear3(tilted->At(0).up, {0, 1, 0}, 1e-12);
}

TEST(CameraTraceFile, RoundTripThroughTheWriterAndALogLineIsATrace) {
  std::string path = ::testing::TempDir() + "/lfview_trace_rt.jsonl";
  std::vector<CameraPose> keys(3);
  for (int i = 0; i < 3; ++i) {
    keys[i].t_ms = 10.0 * i + 0.123456789;
    keys[i].eye = {1.0 / 3.0 + i, 0.1, 2.0};
    keys[i].fov_deg = 40 + i;
  }
  {
    JsonLinesWriter w("camera record");
    ASSERT_TRUE(w.Open(path).ok());
    for (const auto& k : keys) ASSERT_TRUE(w.WriteLine(k.ToJson()).ok());
    ASSERT_TRUE(w.Close().ok());
  }
  auto t = CameraTrace::Load(path);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(t->keys().size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(t->keys()[i].t_ms, keys[i].t_ms);  // full precision
    EXPECT_EQ(t->keys()[i].eye, keys[i].eye);
    EXPECT_EQ(t->keys()[i].fov_deg, keys[i].fov_deg);
  }
  // A frame log line carries the same keys.
  FrameRecord r;
  r.t_ms = 5;
  r.eye = {0, 0, 2.5};
  r.target = {0, 0.1, 0};
  r.up = {0, 1, 0};
  r.fov_deg = 35;
  r.width = 64;
  r.height = 48;
  r.policy = "view";
  nlohmann::json j = r.ToJson();
  EXPECT_EQ(j["width"], 64);
  EXPECT_EQ(j["policy"], "view");
  EXPECT_FALSE(j.contains("image"));
  r.image = "frame_000000.png";
  EXPECT_EQ(r.ToJson()["image"], "frame_000000.png");
  auto fromlog = CameraTrace::Parse(j.dump(), "log");
  ASSERT_TRUE(fromlog.ok()) << fromlog.status().ToString();
  EXPECT_EQ(fromlog->keys()[0].eye, glm::dvec3(0, 0, 2.5));
  EXPECT_EQ(fromlog->keys()[0].fov_deg, 35);
}

TEST(ShippedTraces, GeneratorsMeetTheirDescriptions) {
  for (const std::string& kind : TraceKinds()) {
    auto keys = GenerateTrace({kind, 0, 30});
    ASSERT_TRUE(keys.ok()) << keys.status().ToString();
    ASSERT_GE(keys->size(), 2u);
    EXPECT_EQ(keys->front().t_ms, 0);
    EXPECT_GE(keys->back().t_ms, 10000) << kind;
    EXPECT_LE(keys->back().t_ms, 20000) << kind;
    std::string text;
    for (const auto& k : *keys) {
      EXPECT_TRUE(ValidatePose(k).ok()) << kind << " " << k.t_ms;
      text += k.ToJson().dump() + "\n";
    }
    auto t = CameraTrace::Parse(text, kind);
    ASSERT_TRUE(t.ok()) << t.status().ToString();
    for (const auto& k : *keys) {
      double d = glm::length(k.eye);
      if (kind == "close-inspect") {
        EXPECT_GE(d, 1.3);
        EXPECT_LE(d, 1.6);
      }
      if (kind == "slow-orbit") { EXPECT_NEAR(d, 3.0, 1e-9); }
    }
    if (kind == "head-turns") {
      // The view direction turns ~90 degrees within 200 ms, then holds.
      auto dir = [&](double ms) {
        CameraPose p = t->At(ms);
        return glm::normalize(p.target - p.eye);
      };
      double hold_end = 2500, swing_end = 2700;
      double turn = std::acos(glm::dot(dir(hold_end), dir(swing_end))) * 180 / M_PI;
      EXPECT_NEAR(turn, 90, 1);
      EXPECT_NEAR(glm::dot(dir(100), dir(hold_end)), 1.0, 1e-12);           // held before
      EXPECT_NEAR(glm::dot(dir(swing_end), dir(swing_end + 2000)), 1.0, 1e-12);  // and after
      // The model's sphere stays in view: the view axis is within 50 deg of the centre.
      for (double ms = 0; ms < t->duration_ms(); ms += 10) {
        CameraPose p = t->At(ms);
        double off = std::acos(glm::dot(dir(ms), glm::normalize(-p.eye))) * 180 / M_PI;
        EXPECT_LE(off, 45.0 + 1e-9) << ms;
      }
    }
  }
  EXPECT_FALSE(GenerateTrace({"spin", 0, 30}).ok());
  EXPECT_FALSE(GenerateTrace({"slow-orbit", 10, 30}).ok());
  EXPECT_FALSE(GenerateTrace({"slow-orbit", 0, 0}).ok());
}

Camera Cam(double x) {
  Camera c;
  c.eye = {x, 0, 3};
  return c;
}

TEST(ViewUpdateLimiter, SendsMovesAtMostEvery50MsAndCoalesces) {
  ViewUpdateLimiter l;
  l.MarkSent(Cam(0), 0);
  EXPECT_FALSE(l.ShouldSend(Cam(0), 10));   // unchanged
  EXPECT_FALSE(l.ShouldSend(Cam(1), 20));   // moved, too soon: pending
  EXPECT_TRUE(l.pending(Cam(2)));
  EXPECT_FALSE(l.ShouldSend(Cam(2), 49.9));
  EXPECT_TRUE(l.ShouldSend(Cam(3), 50));    // the camera of that moment
  EXPECT_FALSE(l.pending(Cam(3)));
  EXPECT_FALSE(l.ShouldSend(Cam(3), 500));  // never the same camera twice
  EXPECT_TRUE(l.ShouldSend(Cam(4), 500));
  // Sends over a second of continuous motion, one call per 5 ms: <= 1 per 50 ms.
  int sent = 0;
  for (int i = 1; i <= 200; ++i) sent += l.ShouldSend(Cam(10 + i), 500 + 5.0 * i);
  EXPECT_EQ(sent, 20);
  Camera wide = Cam(4);
  wide.width = 301;  // the aspect changed: a new view
  EXPECT_TRUE(l.pending(wide));
}

TEST(StreamPolicy, ParsesTheThreeNames) {
  for (const char* n : {"view", "breadth-first", "whole-file"}) {
    auto p = ParseStreamPolicy(n);
    ASSERT_TRUE(p.ok());
    EXPECT_STREQ(StreamPolicyName(*p), n);
  }
  auto bad = ParseStreamPolicy("random");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("random"), std::string::npos);
}

}  // namespace
}  // namespace lf::view
