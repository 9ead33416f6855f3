// The frame-rate controller against synthetic cost functions: it converges to
// within 20% of the target, and the chosen depth moves when the cost per unit
// changes (the --simulate-cost factor), both ways. The mode controller
// (--kernel auto) against synthetic per-mode costs: it picks the (kernel,
// depth correction, depth) of the best expected quality that fits.
#include <algorithm>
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

TEST(ModeController, ModesAreOrderedByExpectedQuality) {
  auto m = MakeDrawModes({"constant", "linear-small", "linear-large"}, true);
  ASSERT_EQ(m.size(), 6u);
  std::vector<std::string> got;
  for (const auto& d : m) got.push_back(d.kernel + (d.depth_correct ? "+dc" : ""));
  EXPECT_EQ(got, (std::vector<std::string>{"constant", "linear-small", "constant+dc", "linear-large",
                                           "linear-small+dc", "linear-large+dc"}));
  for (size_t i = 1; i < m.size(); ++i) EXPECT_LE(m[i - 1].quality_bonus, m[i].quality_bonus);
  auto n = MakeDrawModes({"constant", "linear"}, false);  // 2SP: no depth correction
  ASSERT_EQ(n.size(), 2u);
  EXPECT_FALSE(n[0].depth_correct || n[1].depth_correct);
  EXPECT_EQ(n[0].kernel, "constant");
}

// Per-mode synthetic cost: the cost model's units (SppUnits x the kernel's
// polygons x 10 with depth correction, as the SPP view's) and a true cost that
// differs from the model per mode (truth[m]), times the simulated factor.
struct ModeSim {
  std::vector<DrawMode> modes = MakeDrawModes({"constant", "linear-small", "linear-large"}, true);
  double ms_per_unit = 1e-4;
  double factor = 1.0;
  double Units(int m, double q) const {
    double poly = modes[m].kernel == "constant" ? 1.0 : modes[m].kernel == "linear-small" ? 3.0 : 13.0;
    return SppUnits(q) * poly * (modes[m].depth_correct ? 10.0 : 1.0);
  }
  // Depth correction really costs 3x what the model says; linear-large 0.5x.
  double Truth(int m) const {
    return (modes[m].depth_correct ? 3.0 : 1.0) * (modes[m].kernel == "linear-large" ? 0.5 : 1.0);
  }
  double FrameMs(int m, double q) const { return factor * ms_per_unit * Units(m, q) * Truth(m); }
  // The best (mode, depth) by expected quality that truly fits `target_ms`.
  ModeController::Choice Best(double q_max, double target_ms) const {
    ModeController::Choice best;
    double best_quality = -1;
    for (int m = 0; m < static_cast<int>(modes.size()); ++m) {
      double q = FrameRateController::ChooseWithin(0.0, q_max, target_ms, [&](double d) { return FrameMs(m, d); });
      if (FrameMs(m, q) > target_ms) continue;
      if (q + modes[m].quality_bonus > best_quality + 1e-9) {
        best_quality = q + modes[m].quality_bonus;
        best = {m, q};
      }
    }
    return best;
  }
};

ModeController::Choice RunModes(ModeController& c, const ModeSim& sim, int frames, double q_max,
                                std::vector<double>* ms = nullptr) {
  ModeController::Choice ch;
  for (int i = 0; i < frames; ++i) {
    ch = c.Choose(0.0, q_max, [&](int m, double q) { return sim.Units(m, q); });
    double t = sim.FrameMs(ch.mode, ch.depth);
    c.Observe(ch.mode, sim.Units(ch.mode, ch.depth), t);
    if (ms) ms->push_back(t);
  }
  return ch;
}

TEST(ModeController, FirstFrameIsTheCheapestMode) {
  ModeController c(30);
  ModeSim sim;
  c.SetModes(sim.modes);
  auto ch = c.Choose(0.0, 6.0, [&](int m, double q) { return sim.Units(m, q); });
  EXPECT_EQ(ch.mode, 0);
  EXPECT_EQ(ch.depth, 0.0);
  EXPECT_EQ(c.ms_per_unit(0), 0.0);
}

TEST(ModeController, PicksTheBestQualityThatFitsAndFollowsTheCostFactor) {
  ModeController c(30);  // 33.3 ms
  ModeSim sim;
  c.SetModes(sim.modes);
  const double q_max = 6.0;
  // Generous: every mode fits at the deepest level -> linear-large + depth correction there.
  sim.ms_per_unit = 1e-9;
  auto ch = RunModes(c, sim, 30, q_max);
  EXPECT_EQ(sim.modes[ch.mode].kernel, "linear-large");
  EXPECT_TRUE(sim.modes[ch.mode].depth_correct);
  EXPECT_EQ(ch.depth, q_max);
  // A real budget: the controller ends on the best choice the true costs allow
  // (it learns depth correction's 3x from the frames it draws).
  sim.ms_per_unit = 1e-4;
  std::vector<double> ms;
  ch = RunModes(c, sim, 60, q_max, &ms);
  auto best = sim.Best(q_max, c.target_ms());
  EXPECT_EQ(ch.mode, best.mode) << sim.modes[ch.mode].kernel << " dc " << sim.modes[ch.mode].depth_correct;
  EXPECT_NEAR(ch.depth, best.depth, 0.02);
  for (size_t i = ms.size() - 10; i < ms.size(); ++i) EXPECT_LE(ms[i], 1.05 * c.target_ms()) << i;
  const double quality1 = ch.depth + sim.modes[ch.mode].quality_bonus;
  // The cost factor rises 16x: lower expected quality, again the best that fits.
  sim.factor = 16.0;
  ms.clear();
  ch = RunModes(c, sim, 60, q_max, &ms);
  best = sim.Best(q_max, c.target_ms());
  EXPECT_EQ(ch.mode, best.mode) << sim.modes[ch.mode].kernel << " dc " << sim.modes[ch.mode].depth_correct;
  EXPECT_NEAR(ch.depth, best.depth, 0.02);
  EXPECT_LT(ch.depth + sim.modes[ch.mode].quality_bonus, quality1 - 0.5);
  for (size_t i = ms.size() - 10; i < ms.size(); ++i) EXPECT_LE(ms[i], 1.05 * c.target_ms()) << i;
  // And back.
  sim.factor = 1.0;
  ch = RunModes(c, sim, 60, q_max);
  EXPECT_NEAR(ch.depth + sim.modes[ch.mode].quality_bonus, quality1, 0.02);
}

TEST(ModeController, NothingFitsGivesTheCheapestModeAtTheLowestDepth) {
  ModeController c(30);
  ModeSim sim;
  c.SetModes(sim.modes);
  sim.ms_per_unit = 10.0;  // even constant at level 0 is 1 s
  auto ch = RunModes(c, sim, 10, 6.0);
  EXPECT_EQ(ch.mode, 0);
  EXPECT_EQ(ch.depth, 0.0);
}

TEST(ModeController, IgnoresBadSamplesAndUnknownModes) {
  ModeController c(30);
  ModeSim sim;
  c.SetModes(sim.modes);
  c.Observe(0, 0, 10);
  c.Observe(0, 100, NAN);
  c.Observe(-1, 100, 10);
  c.Observe(99, 100, 10);
  EXPECT_FALSE(c.calibrated());
  c.Observe(2, 100, 10);
  EXPECT_DOUBLE_EQ(c.ms_per_unit(2), 0.1);
  EXPECT_DOUBLE_EQ(c.ms_per_unit(5), 0.1);  // not drawn yet: borrows
  EXPECT_EQ(c.ms_per_unit(99), 0.0);
}

}  // namespace
}  // namespace lf::view
