// client_throughput: one client's streaming throughput from a real lfserve on
// loopback, and the time from connect to level 0 complete. Prints one JSON
// object. Not a test (no assertions); run by hand:
//   build/tests/client/client_throughput [--levels 4] [--chunk-bytes 32768] [--runs 3]
#include <chrono>
#include <cstdio>
#include <vector>

#include "client/lib/stream_client.h"
#include "common/util/flags.h"
#include "tests/server/test_support.h"

int main(int argc, char** argv) {
  int levels = 4, runs = 3;
  int64_t chunk_bytes = 32768;
  lf::Flags f("client_throughput", "Streams a synthetic SPP model from lfserve over loopback and times it.");
  f.Add("--levels", &levels, "SPP levels (20 * 4^l pencils each)");
  f.Add("--chunk-bytes", &chunk_bytes, "bytes per pencil chunk (incompressible half, compressible half)");
  f.Add("--runs", &runs, "streams to time");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  std::string dir = lf::testing::MakeTempDir("lf-throughput-");
  auto model = lf::testing::WriteSppModel(dir, "bench", levels, static_cast<size_t>(chunk_bytes));
  auto server = lf::testing::ServerProcess::Start({"--models", dir, "--log-level", "warn"});
  if (!server.ok()) {
    std::fprintf(stderr, "%s\n", server.status().ToString().c_str());
    return 1;
  }
  std::vector<double> mbps, level0_ms;
  uint64_t bytes = 0;
  for (int r = 0; r < runs; ++r) {
    lf::client::StreamOptions o;
    o.connect.port = (*server)->port();
    o.model = "bench";
    auto t0 = std::chrono::steady_clock::now();
    lf::client::StreamClient c(o);
    if (!c.Start().ok()) return 1;
    c.WaitForLevel(0, 60000);
    auto t1 = std::chrono::steady_clock::now();
    lf::Status s = c.Wait(600000);
    auto t2 = std::chrono::steady_clock::now();
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.ToString().c_str());
      return 1;
    }
    bytes = c.stats().bytes_received;
    double secs = std::chrono::duration<double>(t2 - t0).count();
    mbps.push_back(bytes * 8.0 / secs / 1e6);
    level0_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::printf("{\"model_bytes\": %zu, \"stream_bytes\": %llu, \"runs\": %d, \"mbit_per_s\": [",
              model.bytes.size(), static_cast<unsigned long long>(bytes), runs);
  for (size_t i = 0; i < mbps.size(); ++i) std::printf("%s%.0f", i ? ", " : "", mbps[i]);
  std::printf("], \"connect_to_level0_ms\": [");
  for (size_t i = 0; i < level0_ms.size(); ++i) std::printf("%s%.2f", i ? ", " : "", level0_ms[i]);
  std::printf("], \"server_rss_kib\": %lld}\n", static_cast<long long>((*server)->RssKiB()));
  return 0;
}
