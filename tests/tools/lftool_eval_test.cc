// lftool eval: the tiny grid runs end to end (builds, lfserve + lfload
// streaming, renders, comparisons) and writes the CSV, the JSON and every plot;
// bad grids are refused before anything runs.
#include <sys/stat.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "tests/tools/tool_process.h"

namespace {

bool IsPng(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char magic[8] = {};
  f.read(magic, 8);
  return f && std::string(magic, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(line);
  while (std::getline(in, cur, ',')) out.push_back(cur);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

TEST(LftoolEval, TinyGridWritesCsvJsonAndPlots) {
  std::string dir = lf::testing::TempDir("lftool_eval");
  std::string out = dir + "/eval";
  auto r = lf::testing::RunProgram({LFTOOL_BIN, "eval", "--tiny", "--scene", "cube", "--out", out, "--threads", "2"}, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto summary = nlohmann::json::parse(r.out);
  EXPECT_EQ(summary["models"], 4);  // 2 kinds x levels 1,2

  std::ifstream csv(out + "/eval.csv");
  ASSERT_TRUE(csv);
  std::string header;
  std::getline(csv, header);
  std::vector<std::string> cols = SplitCsvLine(header);
  auto col = [&](const std::string& name) {
    auto it = std::find(cols.begin(), cols.end(), name);
    EXPECT_NE(it, cols.end()) << name;
    return static_cast<size_t>(it - cols.begin());
  };
  size_t kind = col("kind"), full = col("full"), bytes = col("bytes"), psnr = col("psnr_db"), ssim = col("ssim"),
         stream = col("stream_ms"), render = col("render_ms"), prefix = col("prefix_level"), build = col("build_s");
  std::set<std::string> kinds;
  int rows = 0, prefixes = 0;
  std::string line;
  while (std::getline(csv, line)) {
    auto f = SplitCsvLine(line);
    ASSERT_EQ(f.size(), cols.size()) << line;
    ++rows;
    kinds.insert(f[kind]);
    EXPECT_GT(std::stod(f[bytes]), 0) << line;
    EXPECT_GT(std::stod(f[psnr]), 5) << line;   // a render of the cube, not noise
    EXPECT_LT(std::stod(f[psnr]), 99) << line;
    EXPECT_GT(std::stod(f[ssim]), 0) << line;
    EXPECT_LE(std::stod(f[ssim]), 1) << line;
    EXPECT_GT(std::stod(f[stream]), 0) << line;
    EXPECT_GT(std::stod(f[render]), 0) << line;
    EXPECT_GT(std::stod(f[build]), 0) << line;
    if (f[full] == "0") ++prefixes;
    EXPECT_GE(std::stoi(f[prefix]), 0);
  }
  EXPECT_EQ(kinds, (std::set<std::string>{"2sp", "spp"}));
  EXPECT_GT(prefixes, 0);
  EXPECT_EQ(rows, summary["rows"].get<int>());

  auto j = nlohmann::json::parse(lf::testing::Slurp(out + "/eval.json"));
  EXPECT_EQ(j["rows"].size(), static_cast<size_t>(rows));
  for (const char* png : {"psnr_vs_bytes.png", "psnr_vs_render_ms.png", "psnr_vs_stream_ms.png", "cost_vs_level.png"}) {
    EXPECT_TRUE(IsPng(out + "/" + png)) << png;
  }
  EXPECT_NE(lf::testing::Slurp(out + "/trade_table.md").find("| model |"), std::string::npos);
}

TEST(LftoolEval, BadGridsAreRefused) {
  std::string dir = lf::testing::TempDir("lftool_eval_bad");
  struct Case {
    std::vector<std::string> args;
    int code;
    std::string message;
  } cases[] = {
      {{"--scene", "cube", "--out", dir + "/x", "--kinds", "3sp"}, 2, "--kinds: unknown kind '3sp'"},
      {{"--scene", "cube", "--out", dir + "/x", "--levels", "a"}, 2, "--levels: 'a' is not an integer"},
      {{"--scene", "cube", "--out", dir + "/x", "--levels", "40"}, 2, "--levels: 40 is outside 0..12"},
      {{"--scene", "cube", "--out", dir + "/x", "--kernels", "cubic"}, 2, "--kernels: unknown kernel 'cubic'"},
      {{"--scene", "cube", "--out", dir + "/x", "--kinds", "2sp", "--kernels", "linear-small"}, 2,
       "no --kernels value applies to 2sp"},
      {{"--scene", "cube", "--out", dir + "/x", "--depth-correct", "maybe"}, 2, "--depth-correct: 'maybe'"},
      {{"--scene", "cube", "--out", dir + "/x", "--thresholds", "-1"}, 2, "--thresholds must be >= 0"},
      {{"--scene", "cube", "--out", dir + "/x", "--views", "9"}, 2, "--views must be in 1..8"},
      {{"--out", dir + "/x"}, 2, "--scene"},
      {{"--scene", "cube", "--out", dir + "/x", "--lfbuild", "/nonexistent/lfbuild"}, 1,
       "--lfbuild /nonexistent/lfbuild: not an executable file"},
      {{"--scene", "no-such-scene", "--out", dir + "/y", "--tiny", "--views", "1"}, 1, "ground truth of view 0"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> a = {LFTOOL_BIN, "eval"};
    a.insert(a.end(), c.args.begin(), c.args.end());
    auto r = lf::testing::RunProgram(a, dir);
    EXPECT_EQ(r.exit_code, c.code) << c.message << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
  }
  struct stat st;
  EXPECT_NE(::stat((dir + "/y/eval.csv").c_str(), &st), 0) << "no CSV after a failed run";
}

// `lftool render --standard-views --truth-dir DIR` makes DIR (and its parents)
// before tracing, caches the truths there, and names a directory it cannot make.
TEST(LftoolRender, StandardViewsMakeTheirTruthDirectory) {
  std::string dir = lf::testing::TempDir("lftool_truth_dir");
  auto b = lf::testing::RunProgram({LFBUILD_BIN, "spp", "--scene", "torus", "--level", "0", "--resolution", "16",
                                    "--quiet", "-o", dir + "/t.lfm"},
                                   dir);
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const std::string truth = dir + "/not/yet/there";
  auto r = lf::testing::RunProgram({LFTOOL_BIN, "render", "--model", dir + "/t.lfm", "--scene", "torus", "--standard-views",
                                    "--width", "24", "--height", "24", "--truth-dir", truth, "--json"},
                                   dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  int exrs = 0;
  for (const auto& e : std::filesystem::directory_iterator(truth)) exrs += e.path().extension() == ".exr";
  EXPECT_EQ(exrs, 8);
  std::ofstream(dir + "/file") << "x";
  auto bad = lf::testing::RunProgram({LFTOOL_BIN, "render", "--model", dir + "/t.lfm", "--scene", "torus", "--standard-views",
                                      "--width", "24", "--height", "24", "--truth-dir", dir + "/file/sub"},
                                     dir);
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("--truth-dir"), std::string::npos) << bad.err;
}

}  // namespace
