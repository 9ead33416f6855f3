// lfserve_view_flood: how much a flood of ViewUpdates from other clients slows
// one bystander's stream. Not a test (no assertions, not in ctest); run by hand:
//   build/tests/server/lfserve_view_flood [--flooders 4] [--rounds 5] [--levels 5] [--chunk-bytes 8192]
//                                         [--view-update-interval-ms N] [--max-client-messages-per-second N]
//
// One lfserve with default settings. Each round streams the whole model to a
// bystander (lf StreamClient) twice, back to back: alone, and while
// `--flooders` raw clients each subscribe to the same model, never read, and
// write ViewUpdates (a different view each) as fast as their sockets take
// them. Prints one JSON object: the bystander's seconds alone and flooded,
// the median per-round ratio flooded / alone, and the updates per second the
// flooders got into the server.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/lib/stream_client.h"
#include "common/util/flags.h"
#include "protocol/framing.h"
#include "tests/server/test_support.h"

namespace {

using Clock = std::chrono::steady_clock;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n == 0 ? 0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int Connect(uint16_t port) {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool SendAll(int fd, const std::string& b) {
  for (size_t done = 0; done < b.size();) {
    long w = ::send(fd, b.data() + done, b.size() - done, MSG_NOSIGNAL);
    if (w <= 0) return false;
    done += static_cast<size_t>(w);
  }
  return true;
}

// Subscribes, then writes ViewUpdates until `stop`; returns how many it sent.
uint64_t Flood(uint16_t port, const std::string& model, const std::atomic<bool>& stop) {
  int fd = Connect(port);
  if (fd < 0) return 0;
  std::string out;
  lf::proto::ClientMessage h;
  h.mutable_hello()->set_protocol_version(1);
  h.mutable_hello()->set_client_name("flooder");
  (void)lf::proto::AppendFrame(h, 1 << 20, &out);
  lf::proto::ClientMessage s;
  s.mutable_subscribe()->set_stream_id(1);
  s.mutable_subscribe()->set_model(model);
  (void)lf::proto::AppendFrame(s, 1 << 20, &out);
  SendAll(fd, out);
  // 1,000 different views, written over and over.
  std::string burst;
  const int kViews = 1000;
  for (int i = 0; i < kViews; ++i) {
    lf::proto::ClientMessage u;
    u.mutable_view_update()->set_stream_id(1);
    lf::proto::View* v = u.mutable_view_update()->mutable_view();
    double a = i * 2 * M_PI / kViews;
    v->mutable_eye()->set_x(3 * std::cos(a));
    v->mutable_eye()->set_z(3 * std::sin(a));
    v->mutable_direction()->set_x(-std::cos(a));
    v->mutable_direction()->set_z(-std::sin(a));
    v->set_fov_y_deg(40);
    v->set_aspect(1);
    (void)lf::proto::AppendFrame(u, 1 << 20, &burst);
  }
  uint64_t sent = 0;
  while (!stop.load(std::memory_order_relaxed)) {
    if (!SendAll(fd, burst)) break;
    sent += kViews;
  }
  ::close(fd);
  return sent;
}

double StreamSeconds(uint16_t port, const std::string& model) {
  lf::client::StreamOptions o;
  o.connect.port = port;
  o.model = model;
  o.client_name = "bystander";
  lf::client::StreamClient c(o);
  auto t0 = Clock::now();
  lf::Status s = c.Start();
  if (s.ok()) s = c.Wait(120000);
  if (!s.ok()) {
    std::fprintf(stderr, "bystander: %s\n", s.ToString().c_str());
    return -1;
  }
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  int levels = 5;
  int64_t flooders = 4, rounds = 5, chunk_bytes = 8192, interval_ms = -1, max_messages = -1;
  lf::Flags flags("lfserve_view_flood",
                  "A bystander's stream time alone and while other clients flood lfserve with ViewUpdates.");
  flags.Add("--flooders", &flooders, "clients sending ViewUpdates as fast as they can");
  flags.Add("--rounds", &rounds, "alone/flooded pairs");
  lf::testing::AddSyntheticSppFlags(&flags, &levels, &chunk_bytes);
  flags.Add("--view-update-interval-ms", &interval_ms,
            "passed to lfserve (0: every update takes effect, no coalescing; -1: lfserve's default)");
  flags.Add("--max-client-messages-per-second", &max_messages, "passed to lfserve (0: no limit; -1: lfserve's default)");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  const std::string dir = lf::testing::MakeTempDir("lfserve-flood-");
  lf::testing::SyntheticModel m =
      lf::testing::WriteSppModel(dir, "spp", levels, static_cast<size_t>(chunk_bytes));
  std::vector<std::string> args = {"--models", dir, "--log-level", "warn"};
  if (interval_ms >= 0) {
    args.push_back("--view-update-interval-ms");
    args.push_back(std::to_string(interval_ms));
  }
  if (max_messages >= 0) {
    args.push_back("--max-client-messages-per-second");
    args.push_back(std::to_string(max_messages));
  }
  auto server = lf::testing::ServerProcess::Start(args);
  if (!server.ok()) {
    std::fprintf(stderr, "%s\n", server.status().ToString().c_str());
    return 1;
  }
  const uint16_t port = (*server)->port();
  std::vector<double> alone, flooded, ratio, rates;
  for (int64_t r = 0; r < rounds; ++r) {
    double a = StreamSeconds(port, "spp");
    std::atomic<bool> stop{false};
    std::vector<uint64_t> sent(static_cast<size_t>(flooders));
    std::vector<std::thread> th;
    for (int64_t f = 0; f < flooders; ++f) th.emplace_back([&, f] { sent[f] = Flood(port, "spp", stop); });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the flood is under way
    auto t0 = Clock::now();
    double b = StreamSeconds(port, "spp");
    stop = true;
    for (auto& t : th) t.join();
    double secs = std::chrono::duration<double>(Clock::now() - t0).count() + 0.3;
    uint64_t total = 0;
    for (uint64_t s : sent) total += s;
    if (a <= 0 || b <= 0) return 1;
    alone.push_back(a);
    flooded.push_back(b);
    ratio.push_back(b / a);
    rates.push_back(static_cast<double>(total) / secs);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // flooders' sessions close
  }
  std::ifstream la("/proc/loadavg");
  double load = -1;
  la >> load;
  nlohmann::json j;
  j["model_bytes"] = m.bytes.size();
  j["flooders"] = flooders;
  j["view_update_interval_ms"] = interval_ms;
  j["max_client_messages_per_second"] = max_messages;
  j["bystander_seconds_alone"] = alone;
  j["bystander_seconds_flooded"] = flooded;
  j["ratio_flooded_over_alone"] = ratio;
  j["median_ratio"] = Median(ratio);
  j["view_updates_per_second_median"] = Median(rates);
  j["load_average"] = load;
  std::printf("%s\n", j.dump(2).c_str());
  return 0;
}
