// The frame-rate controller against synthetic cost functions: it converges to
// within 20% of the target, and the chosen depth moves when the cost per unit
// changes (the --simulate-cost factor), both ways.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "client/lfview/frame_controller.h"

namespace lf::view {
namespace {

// SPP-like cost: pencils in view grow by 4 per level; fractional depth refines
// a share of them, each refinement adding 3 pencils.
double SppUnits(double q) {
  int l = static_cast<int>(std::floor(q));
  double f = q - l;
  double n = 100.0 * std::pow(4.0, l);
  return n * (1.0 + 3.0 * f);
}

struct Sim {
  double overhead_ms = 2.0;
  double ms_per_unit = 0.001;
  double factor = 1.0;
  double noise = 0.0;  // relative, uniform
  std::mt19937 rng{1234};
  double FrameMs(double units) {
    std::uniform_real_distribution<double> d(-noise, noise);
    return factor * (overhead_ms + ms_per_unit * units) * (1.0 + d(rng));
  }
};

// Runs `frames` frames; returns the depth and frame time of each.
void RunFrames(FrameRateController& c, Sim& sim, int frames, double q_max, std::vector<double>* depth,
         std::vector<double>* ms) {
  for (int i = 0; i < frames; ++i) {
    double q = c.Choose(0.0, q_max, SppUnits);
    double u = SppUnits(q);
    double t = sim.FrameMs(u);
    c.Observe(u, t);
    depth->push_back(q);
    ms->push_back(t);
  }
}

TEST(FrameRateController, FirstFrameIsCheapest) {
  FrameRateController c(30);
  EXPECT_FALSE(c.calibrated());
  EXPECT_EQ(c.Choose(0.0, 6.0, SppUnits), 0.0);
  EXPECT_TRUE(std::isinf(c.BudgetUnits()));
}

TEST(FrameRateController, ConvergesWithin20PercentAndFollowsCostFactor) {
  FrameRateController c(30);  // 33.3 ms
  Sim sim;
  sim.ms_per_unit = 0.0005;
  std::vector<double> depth, ms;
  RunFrames(c, sim, 30, 8.0, &depth, &ms);
  for (int i = 20; i < 30; ++i) EXPECT_NEAR(ms[i], c.target_ms(), 0.2 * c.target_ms()) << "frame " << i;
  double q1 = depth.back();
  EXPECT_GT(q1, 0.0);
  EXPECT_LT(q1, 8.0);

  sim.factor = 4.0;  // raised: must draw less
  depth.clear(); ms.clear();
  RunFrames(c, sim, 30, 8.0, &depth, &ms);
  for (int i = 20; i < 30; ++i) EXPECT_NEAR(ms[i], c.target_ms(), 0.2 * c.target_ms()) << "frame " << i;
  double q2 = depth.back();
  EXPECT_LT(q2, q1 - 0.5);

  sim.factor = 1.0;  // lowered again: back to the first depth
  depth.clear(); ms.clear();
  RunFrames(c, sim, 30, 8.0, &depth, &ms);
  for (int i = 20; i < 30; ++i) EXPECT_NEAR(ms[i], c.target_ms(), 0.2 * c.target_ms()) << "frame " << i;
  EXPECT_NEAR(depth.back(), q1, 0.05);
}

TEST(FrameRateController, SettlesUnderNoise) {
  FrameRateController c(60);
  Sim sim;
  sim.noise = 0.1;
  sim.ms_per_unit = 0.0002;
  std::vector<double> depth, ms;
  RunFrames(c, sim, 80, 8.0, &depth, &ms);
  // The median of the last 40 frames is within 20%; every one within 35%.
  std::vector<double> tail(ms.end() - 40, ms.end());
  std::nth_element(tail.begin(), tail.begin() + 20, tail.end());
  EXPECT_NEAR(tail[20], c.target_ms(), 0.2 * c.target_ms());
  for (size_t i = ms.size() - 40; i < ms.size(); ++i) EXPECT_NEAR(ms[i], c.target_ms(), 0.35 * c.target_ms());
}

TEST(FrameRateController, SaturatesAtBothEnds) {
  FrameRateController c(30);
  Sim cheap;
  cheap.ms_per_unit = 1e-9;
  cheap.overhead_ms = 0.5;
  std::vector<double> depth, ms;
  RunFrames(c, cheap, 10, 5.0, &depth, &ms);
  EXPECT_EQ(depth.back(), 5.0);  // everything fits: draw the deepest

  FrameRateController d(30);
  Sim dear;
  dear.ms_per_unit = 10.0;  // even level 0 (100 units) is 1 s
  depth.clear(); ms.clear();
  RunFrames(d, dear, 10, 5.0, &depth, &ms);
  EXPECT_EQ(depth.back(), 0.0);
}

TEST(FrameRateController, IgnoresBadSamples) {
  FrameRateController c(30);
  c.Observe(0, 10);
  c.Observe(100, 0);
  c.Observe(NAN, 10);
  c.Observe(100, INFINITY);
  c.Observe(-5, 10);
  EXPECT_FALSE(c.calibrated());
  c.Observe(100, 10);
  EXPECT_DOUBLE_EQ(c.ms_per_unit(), 0.1);
  // A single wild frame moves the estimate at most 4x before smoothing.
  c.Observe(100, 1e9);
  EXPECT_LE(c.ms_per_unit(), 0.1 * std::pow(4.0, 0.35) * 1.0001);
}

TEST(FrameRateController, TargetChangeMovesDepth) {
  FrameRateController c(30);
  Sim sim;
  sim.ms_per_unit = 0.0005;
  std::vector<double> depth, ms;
  RunFrames(c, sim, 30, 8.0, &depth, &ms);
  double q30 = depth.back();
  c.set_target_fps(120);
  depth.clear(); ms.clear();
  RunFrames(c, sim, 30, 8.0, &depth, &ms);
  EXPECT_LT(depth.back(), q30);
  EXPECT_NEAR(ms.back(), 1000.0 / 120, 0.2 * 1000.0 / 120);
  c.set_target_fps(0);    // ignored
  c.set_target_fps(NAN);  // ignored
  EXPECT_NEAR(c.target_fps(), 120, 1e-9);
}

TEST(FrameRateController, DegenerateRange) {
  FrameRateController c(30);
  c.Observe(10, 10);
  EXPECT_EQ(c.Choose(2.0, 2.0, SppUnits), 2.0);
  EXPECT_EQ(c.Choose(3.0, 1.0, SppUnits), 3.0);
}

}  // namespace
}  // namespace lf::view
