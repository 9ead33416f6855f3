// lftool eval-session's parts: bandwidth-trace and viewer-log parsers (good,
// truncated, oversized, corrupted input), the time-to-SSIM and recovery logic,
// the compared-frame choice, the ground-truth cache, the paced relay and the
// network-namespace link (as root, where namespaces work).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "server/lftool/session/bandwidth_trace.h"
#include "server/lftool/session/session_quality.h"
#include "server/lftool/session/shaped_link.h"

namespace lf::tool {
namespace {

// ---- Bandwidth traces ---------------------------------------------------------

TEST(BandwidthTrace, ParsesStepsCommentsAndSeparators) {
  auto t = BandwidthTrace::Parse("# a trace\n0, 25\n\n4000 5\r\n  8000,\t50  \n", "t.txt");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(t->steps().size(), 3u);
  EXPECT_DOUBLE_EQ(t->MbitAt(0), 25);
  EXPECT_DOUBLE_EQ(t->MbitAt(3999.9), 25);
  EXPECT_DOUBLE_EQ(t->MbitAt(4000), 5);
  EXPECT_DOUBLE_EQ(t->MbitAt(1e9), 50);
  EXPECT_DOUBLE_EQ(t->MbitAt(-5), 25);
  EXPECT_DOUBLE_EQ(t->BytesPerSecondAt(0), 25e6 / 8);
  EXPECT_EQ(t->Describe(), "25@0,5@4000,50@8000");
  EXPECT_EQ(BandwidthTrace::Constant(5).Describe(), "5");
}

void ExpectTraceError(const std::string& text, const std::string& where, const std::string& what) {
  auto t = BandwidthTrace::Parse(text, "b.txt");
  ASSERT_FALSE(t.ok()) << text;
  EXPECT_NE(t.status().message().find(where), std::string::npos) << t.status().message();
  EXPECT_NE(t.status().message().find(what), std::string::npos) << t.status().message();
}

TEST(BandwidthTrace, BadInputNamesTheLine) {
  ExpectTraceError("", "b.txt", "no steps");
  ExpectTraceError("# only a comment\n", "b.txt", "no steps");
  ExpectTraceError("0, 25\n1000\n", "b.txt:2", "fields");                     // truncated line
  ExpectTraceError("0, 25\n1000, 5, 7\n", "b.txt:2", "fields");               // extra field
  ExpectTraceError("0, 2x5\n", "b.txt:1", "mbit");                            // corrupted number
  ExpectTraceError("0, 0\n", "b.txt:1", "mbit");                              // zero rate
  ExpectTraceError("0, -3\n", "b.txt:1", "mbit");
  ExpectTraceError("0, 1e9\n", "b.txt:1", "mbit");                            // oversized rate
  ExpectTraceError("0, nan\n", "b.txt:1", "mbit");
  ExpectTraceError("-1, 5\n", "b.txt:1", "t_ms");
  ExpectTraceError("100, 5\n", "b.txt:1", "first step");
  ExpectTraceError("0, 5\n200, 6\n200, 7\n", "b.txt:3", "not after");        // not increasing
  ExpectTraceError("0, 5\n\n# x\n100, 6\n50, 7\n", "b.txt:5", "not after");   // line numbers count blanks
  ExpectTraceError(std::string("0, 5\0\n", 6), "b.txt:1", "mbit");           // binary junk
}

TEST(BandwidthTrace, LoadNamesAMissingFile) {
  auto t = BandwidthTrace::Load("/nonexistent/trace.txt");
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("/nonexistent/trace.txt"), std::string::npos);
}

TEST(BandwidthTrace, TbfArgsScaleBurstWithRate) {
  auto a = TbfArgs(25);
  ASSERT_EQ(a.size(), 6u);
  EXPECT_EQ(a[0], "rate");
  EXPECT_EQ(a[1], "25000kbit");
  EXPECT_EQ(a[3], "16384b");  // 4 ms of 25 Mbit/s is 12.5 kB: the floor holds
  EXPECT_EQ(TbfArgs(100)[3], "50000b");
  EXPECT_EQ(TbfArgs(0.001)[1], "8kbit");
}

// ---- Viewer log ---------------------------------------------------------------

std::string Line(double t, int levels, const std::string& extra = "") {
  char b[512];
  std::snprintf(b, sizeof b,
                "{\"frame\":%d,\"t_ms\":%g,\"levels_complete\":%d,\"bytes_received\":%d,\"eye\":[0,0.5,3],"
                "\"target\":[0,0,0],\"up\":[0,1,0],\"fov_deg\":40,\"width\":64,\"height\":48,"
                "\"image\":\"frame_%d.png\",\"policy\":\"view\",\"kernel\":\"constant\"%s}",
                static_cast<int>(t / 10), t, levels, levels * 1000, static_cast<int>(t / 10), extra.c_str());
  return b;
}

TEST(FrameLog, ParsesCamerasAndKeys) {
  auto f = ParseFrameLog(Line(0, 0) + "\n\n" + Line(33, 1, ",\"complete\":true") + "\n", "log");
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->size(), 2u);
  const LoggedFrame& b = (*f)[1];
  EXPECT_EQ(b.frame, 3);
  EXPECT_DOUBLE_EQ(b.t_ms, 33);
  EXPECT_EQ(b.levels_complete, 1);
  EXPECT_EQ(b.bytes_received, 1000u);
  EXPECT_EQ(b.camera.eye, glm::dvec3(0, 0.5, 3));
  EXPECT_EQ(b.camera.up, glm::dvec3(0, 1, 0));
  EXPECT_DOUBLE_EQ(b.camera.fov_y_deg, 40);
  EXPECT_EQ(b.camera.width, 64);
  EXPECT_EQ(b.camera.height, 48);
  EXPECT_EQ(b.image, "frame_3.png");
  EXPECT_EQ(b.policy, "view");
  EXPECT_TRUE(b.complete);
  EXPECT_FALSE((*f)[0].complete);
}

TEST(FrameLog, DropsOnlyATruncatedLastLine) {
  std::string whole = Line(0, 0) + "\n" + Line(10, 0) + "\n";
  std::string cut = Line(20, 1);
  auto f = ParseFrameLog(whole + cut.substr(0, cut.size() / 2), "log");
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->size(), 2u);
  // The same cut line in the middle is an error naming line 2.
  auto g = ParseFrameLog(Line(0, 0) + "\n" + cut.substr(0, cut.size() / 2) + "\n" + Line(30, 1) + "\n", "log");
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.status().message().find("log:2"), std::string::npos) << g.status().message();
}

void ExpectLogError(const std::string& line, const std::string& what) {
  auto f = ParseFrameLog(Line(0, 0) + "\n" + line + "\n", "v.jsonl");
  ASSERT_FALSE(f.ok()) << line;
  EXPECT_NE(f.status().message().find("v.jsonl:2"), std::string::npos) << f.status().message();
  EXPECT_NE(f.status().message().find(what), std::string::npos) << f.status().message();
}

TEST(FrameLog, BadLinesNameTheProblem) {
  ExpectLogError("[1,2,3]", "not a JSON object");
  ExpectLogError("{\"frame\":1}", "missing key 't_ms'");
  ExpectLogError(R"({"frame":1,"t_ms":5,"levels_complete":0,"bytes_received":0,"target":[0,0,0],"up":[0,1,0],"fov_deg":40,"width":8,"height":8})",
                 "missing key 'eye'");
  ExpectLogError(R"({"frame":1,"t_ms":5,"levels_complete":0,"bytes_received":0,"eye":[0,0],"target":[0,0,0],"up":[0,1,0],"fov_deg":40,"width":8,"height":8})",
                 "'eye' is not an array of 3");
  ExpectLogError(R"({"frame":1,"t_ms":5,"levels_complete":0,"bytes_received":0,"eye":[0,0,"x"],"target":[0,0,0],"up":[0,1,0],"fov_deg":40,"width":8,"height":8})",
                 "finite");
  ExpectLogError(R"({"frame":1,"t_ms":5,"levels_complete":0,"bytes_received":0,"eye":[0,0,3],"target":[0,0,0],"up":[0,1,0],"fov_deg":190,"width":8,"height":8})",
                 "fov_deg");
  ExpectLogError(R"({"frame":1,"t_ms":5,"levels_complete":0,"bytes_received":0,"eye":[0,0,3],"target":[0,0,0],"up":[0,1,0],"fov_deg":40,"width":99999,"height":8})",
                 "width");  // oversized
  ExpectLogError(R"({"frame":1,"t_ms":5,"levels_complete":0,"bytes_received":0,"eye":[0,0,3],"target":[0,0,3],"up":[0,1,0],"fov_deg":40,"width":8,"height":8})",
                 "same point");
  ExpectLogError(R"({"frame":1.5,"t_ms":5,"levels_complete":0,"bytes_received":0,"eye":[0,0,3],"target":[0,0,0],"up":[0,1,0],"fov_deg":40,"width":8,"height":8})",
                 "'frame'");
  ExpectLogError(R"({"frame":1,"t_ms":"5","levels_complete":0,"bytes_received":0,"eye":[0,0,3],"target":[0,0,0],"up":[0,1,0],"fov_deg":40,"width":8,"height":8})",
                 "'t_ms' is not a number");
  ExpectLogError(Line(40, 0, ",\"image\":\"/etc/passwd\"").replace(Line(40, 0).find("\"image\":\"frame_4.png\","), 22, ""),
                 "'image'");
  ExpectLogError("{\"frame\":1,\"t_ms\":5 garbage", "not JSON");
}

TEST(FrameLog, TimeMustNotGoBack) {
  auto f = ParseFrameLog(Line(50, 0) + "\n" + Line(40, 0) + "\n", "v.jsonl");
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("back in time"), std::string::npos);
}

// ---- Time to a sustained SSIM, recoveries ----------------------------------------

std::vector<QualitySample> S(std::initializer_list<std::pair<double, double>> v) {
  std::vector<QualitySample> out;
  for (auto [t, s] : v) out.push_back({t, s});
  return out;
}

TEST(TimeToSustained, FirstTimeItStaysAbove) {
  auto rising = S({{0, 0.3}, {100, 0.8}, {200, 0.91}, {300, 0.96}, {400, 0.97}});
  EXPECT_EQ(TimeToSustained(rising, 0.90), 200);
  EXPECT_EQ(TimeToSustained(rising, 0.95), 300);
  // A dip later moves the answer past the dip.
  auto dip = S({{0, 0.5}, {100, 0.96}, {200, 0.7}, {300, 0.95}, {400, 0.99}});
  EXPECT_EQ(TimeToSustained(dip, 0.95), 300);  // "at or above" counts 0.95
  // Ending below: never.
  EXPECT_FALSE(TimeToSustained(S({{0, 0.96}, {100, 0.94}}), 0.95).has_value());
  EXPECT_FALSE(TimeToSustained({}, 0.9).has_value());
  // Above from the start.
  EXPECT_EQ(TimeToSustained(S({{12, 0.99}, {40, 0.98}}), 0.95), 12);
}

TEST(Recoveries, MeasuresDipsAfterFirstReaching) {
  auto s = S({{0, 0.2}, {100, 0.5}, {200, 0.96}, {300, 0.90}, {400, 0.91}, {500, 0.97}, {600, 0.93}, {700, 0.96}});
  Recovery r = Recoveries(s, 0.95);
  EXPECT_EQ(r.dips, 2);
  EXPECT_DOUBLE_EQ(r.max_ms, 200);  // 300 -> 500
  EXPECT_FALSE(r.unrecovered);
  Recovery u = Recoveries(S({{0, 0.96}, {100, 0.5}, {200, 0.6}}), 0.95);
  EXPECT_EQ(u.dips, 1);
  EXPECT_TRUE(u.unrecovered);
  Recovery never = Recoveries(S({{0, 0.5}, {100, 0.6}}), 0.95);  // never reached: no dips
  EXPECT_EQ(never.dips, 0);
  EXPECT_FALSE(never.unrecovered);
}

TEST(TimeWeightedMean, EachSampleHoldsUntilTheNext) {
  // 0.5 for 100 ms, 1.0 for 300 ms (to the end at 400).
  EXPECT_DOUBLE_EQ(TimeWeightedMean(S({{100, 0.5}, {200, 1.0}}), 500), (0.5 * 100 + 1.0 * 300) / 400);
  EXPECT_DOUBLE_EQ(TimeWeightedMean(S({{0, 0.8}}), 1000), 0.8);
  EXPECT_TRUE(std::isnan(TimeWeightedMean({}, 1000)));
  EXPECT_TRUE(std::isnan(TimeWeightedMean(S({{1000, 0.8}}), 1000)));  // no time on screen
}

TEST(ChooseCompared, StrideLimitAndLast) {
  EXPECT_EQ(ChooseCompared(0, 1, 10), std::vector<size_t>{});
  EXPECT_EQ(ChooseCompared(5, 1, 0), (std::vector<size_t>{0, 1, 2, 3, 4}));
  EXPECT_EQ(ChooseCompared(7, 3, 0), (std::vector<size_t>{0, 3, 6}));
  EXPECT_EQ(ChooseCompared(8, 3, 0), (std::vector<size_t>{0, 3, 6, 7}));
  auto c = ChooseCompared(1000, 1, 10);
  EXPECT_LE(c.size(), 10u);
  EXPECT_GE(c.size(), 9u);
  EXPECT_EQ(c.front(), 0u);
  EXPECT_EQ(c.back(), 999u);
  EXPECT_TRUE(std::is_sorted(c.begin(), c.end()));
  EXPECT_EQ(std::adjacent_find(c.begin(), c.end()), c.end());
}

// ---- Ground-truth cache -------------------------------------------------------

TEST(GroundTruthCache, RendersEachCameraOnceAndMatchesTheTruthRenderer) {
  auto cache = GroundTruthCache::Create("cube", 1, 2);
  ASSERT_TRUE(cache.ok()) << cache.status().ToString();
  Camera a;
  a.eye = {2, 1, 2};
  a.width = 24;
  a.height = 20;
  Camera b = a;
  b.eye.x = std::nextafter(2.0, 3.0);  // a different camera, however close
  const Image& ia = (*cache)->Get(a);
  (void)(*cache)->Get(a);
  (void)(*cache)->Get(b);
  (void)(*cache)->Get(a);
  EXPECT_EQ((*cache)->renders(), 2);
  EXPECT_EQ((*cache)->lookups(), 4);
  auto scene = LoadScene("cube");
  ASSERT_TRUE(scene.ok());
  auto tracer = Tracer::Create(std::move(*scene));
  ASSERT_TRUE(tracer.ok());
  Image direct = RenderGroundTruth(**tracer, a, 1, 2);
  EXPECT_EQ((*cache)->Get(a).rgb, direct.rgb);
  EXPECT_EQ(ia.width, 24);
  EXPECT_NE(CameraKey(a), CameraKey(b));
}

TEST(GroundTruthCache, EvictsBeyondItsBudgetAndNamesABadScene) {
  auto cache = GroundTruthCache::Create("cube", 1, 1, /*max_bytes=*/8 * 8 * 3 * 4);  // one 8x8 image
  ASSERT_TRUE(cache.ok());
  Camera a;
  a.width = a.height = 8;
  Camera b = a;
  b.eye.y = 0.5;
  (void)(*cache)->Get(a);
  (void)(*cache)->Get(b);
  (void)(*cache)->Get(a);  // evicted by b: rendered again
  EXPECT_EQ((*cache)->renders(), 3);
  auto bad = GroundTruthCache::Create("no-such-scene-xyz", 1, 1);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("no-such-scene-xyz"), std::string::npos) << bad.status().message();
}

// ---- Paced relay --------------------------------------------------------------

// A one-connection TCP source on 127.0.0.1 that writes `bytes` (a pattern) and
// counts what it reads.
class Source {
 public:
  explicit Source(size_t bytes) : bytes_(bytes) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    EXPECT_EQ(::listen(fd_, 1), 0);
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] {
      int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) return;
      std::vector<char> buf(bytes_);
      for (size_t i = 0; i < buf.size(); ++i) buf[i] = static_cast<char>(i * 7 + 3);
      size_t off = 0;
      while (off < buf.size()) {
        ssize_t w = ::send(c, buf.data() + off, buf.size() - off, MSG_NOSIGNAL);
        if (w <= 0) break;
        off += static_cast<size_t>(w);
      }
      ::close(c);
    });
  }
  ~Source() {
    ::shutdown(fd_, SHUT_RDWR);
    ::close(fd_);
    thread_.join();
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

 private:
  size_t bytes_;
  int fd_ = -1, port_ = 0;
  std::thread thread_;
};

int ConnectTo(const std::string& addr) {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(std::stoi(addr.substr(addr.rfind(':') + 1))));
  ::inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

TEST(PacedRelay, ForwardsEveryByteAndNeverBeatsTheTrace) {
  // 16 Mbit/s for 300 ms, then 80 Mbit/s: 600 kB + 400 kB arrive in about 0.4 s;
  // at a constant 16 Mbit/s they would take 0.5 s.
  auto trace = BandwidthTrace::Parse("0, 16\n300, 80\n", "t");
  ASSERT_TRUE(trace.ok());
  const size_t total = 1000000;
  Source src(total);
  PacedRelay relay;
  ASSERT_TRUE(relay.Start(src.address(), *trace).ok());
  relay.StartClock();
  auto t0 = std::chrono::steady_clock::now();
  int fd = ConnectTo(relay.address());
  ASSERT_GE(fd, 0);
  std::vector<char> buf(65536);
  size_t got = 0, at_200ms = 0;
  bool same = true;
  bool sampled = false;
  for (;;) {
    ssize_t n = ::read(fd, buf.data(), buf.size());
    if (n <= 0) break;
    for (ssize_t i = 0; i < n; ++i) same &= buf[i] == static_cast<char>((got + i) * 7 + 3);
    got += static_cast<size_t>(n);
    double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!sampled && ms >= 200) {
      at_200ms = got;
      sampled = true;
    }
  }
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ::close(fd);
  EXPECT_EQ(got, total);
  EXPECT_TRUE(same) << "bytes changed on the way";
  // The pacer may only be slower than the link (a loaded machine), never faster:
  // by 200 ms at most 200 ms of 16 Mbit/s (400 kB) plus one chunk may have passed.
  EXPECT_LE(at_200ms, 400000u + 16384u);
  EXPECT_GE(seconds, 0.30 + 400000.0 / 10e6 - 0.02);
  EXPECT_EQ(relay.bytes_down(), total);
  relay.Stop();
}

// ---- Network namespaces ---------------------------------------------------------

bool Exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

TEST(NetnsLink, MadeAndDeletedOrRefusedWithAReason) {
  std::string dir = ::testing::TempDir() + "/netns_link." + std::to_string(::getpid());
  ::mkdir(dir.c_str(), 0755);
  auto link = MakeNetnsLink(BandwidthTrace::Constant(10), dir);
  if (::geteuid() != 0) {
    ASSERT_FALSE(link.ok());
    EXPECT_NE(link.status().message().find("root"), std::string::npos) << link.status().message();
    return;
  }
  if (!link.ok()) {
    // Root without working namespaces (a container): the reason is named and
    // nothing is left behind.
    EXPECT_FALSE(link.status().message().empty());
    EXPECT_FALSE(Exists("/run/netns/" + NetnsPrefix() + "0-s"));
    return;
  }
  EXPECT_EQ((*link)->kind(), "netns-tbf");
  std::string desc = (*link)->Describe();
  size_t at = desc.find(NetnsPrefix());
  ASSERT_NE(at, std::string::npos) << desc;
  std::string ns_s = desc.substr(at, desc.find(' ', at) - at);
  EXPECT_TRUE(Exists("/run/netns/" + ns_s)) << ns_s;
  ASSERT_EQ((*link)->ServerPrefix().size(), 4u);
  EXPECT_EQ((*link)->ServerPrefix()[3], ns_s);
  EXPECT_EQ((*link)->ServerListenAddress().rfind("10.", 0), 0u);
  (*link)->StartClock();
  (*link)->Stop();
  EXPECT_FALSE(Exists("/run/netns/" + ns_s));
  std::string ns_c = ns_s;
  ns_c.back() = 'c';
  EXPECT_FALSE(Exists("/run/netns/" + ns_c));
}

}  // namespace
}  // namespace lf::tool
