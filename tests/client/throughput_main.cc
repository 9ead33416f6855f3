// client_throughput: one client's streaming throughput from a real lfserve on
// loopback, and the time from connect to level 0 complete. Prints one JSON
// object. Not a test (no assertions); run by hand:
//   build/tests/client/client_throughput [--levels 4] [--chunk-bytes 32768] [--runs 3]
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

#include "client/lib/stream_client.h"
#include "common/util/flags.h"
#include "tests/server/test_support.h"

namespace {

// The same number of bytes through a bare loopback TCP connection (one
// sender thread, 256 KiB writes and reads): what the wire allows, iperf3-like.
double RawTcpMbps(uint64_t bytes) {
  int ls = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(ls, reinterpret_cast<sockaddr*>(&a), sizeof a);
  ::listen(ls, 1);
  socklen_t len = sizeof a;
  ::getsockname(ls, reinterpret_cast<sockaddr*>(&a), &len);
  std::thread sender([&] {
    int s = ::accept(ls, nullptr, nullptr);
    std::vector<char> buf(256 * 1024, 'x');
    uint64_t left = bytes;
    while (left > 0) {
      long w = ::send(s, buf.data(), std::min<uint64_t>(left, buf.size()), MSG_NOSIGNAL);
      if (w <= 0) break;
      left -= static_cast<uint64_t>(w);
    }
    ::close(s);
  });
  int c = ::socket(AF_INET, SOCK_STREAM, 0);
  auto t0 = std::chrono::steady_clock::now();
  ::connect(c, reinterpret_cast<sockaddr*>(&a), sizeof a);
  std::vector<char> buf(256 * 1024);
  uint64_t got = 0;
  for (;;) {
    long r = ::recv(c, buf.data(), buf.size(), 0);
    if (r <= 0) break;
    got += static_cast<uint64_t>(r);
  }
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sender.join();
  ::close(c);
  ::close(ls);
  return got * 8.0 / secs / 1e6;
}

}  // namespace

int main(int argc, char** argv) {
  int levels = 4, runs = 3;
  int64_t chunk_bytes = 32768;
  lf::Flags f("client_throughput", "Streams a synthetic SPP model from lfserve over loopback and times it.");
  f.Add("--levels", &levels, "SPP levels (20 * 4^l pencils each)");
  f.Add("--chunk-bytes", &chunk_bytes, "bytes per pencil chunk (incompressible half, compressible half)");
  f.Add("--runs", &runs, "streams to time");
  std::string send_queue = "262144", threads = "2";
  f.Add("--send-queue-bytes", &send_queue, "lfserve --send-queue-bytes");
  f.Add("--threads", &threads, "lfserve --threads");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  std::string dir = lf::testing::MakeTempDir("lf-throughput-");
  auto model = lf::testing::WriteSppModel(dir, "bench", levels, static_cast<size_t>(chunk_bytes));
  auto server = lf::testing::ServerProcess::Start({"--models", dir, "--log-level", "warn",
                                                   "--send-queue-bytes", send_queue, "--threads", threads});
  if (!server.ok()) {
    std::fprintf(stderr, "%s\n", server.status().ToString().c_str());
    return 1;
  }
  std::vector<double> mbps, level0_ms, raw_mbps;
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
    raw_mbps.push_back(RawTcpMbps(bytes));
    level0_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::printf("{\"model_bytes\": %zu, \"stream_bytes\": %llu, \"runs\": %d, \"mbit_per_s\": [",
              model.bytes.size(), static_cast<unsigned long long>(bytes), runs);
  for (size_t i = 0; i < mbps.size(); ++i) std::printf("%s%.0f", i ? ", " : "", mbps[i]);
  std::printf("], \"raw_tcp_mbit_per_s\": [");
  for (size_t i = 0; i < raw_mbps.size(); ++i) std::printf("%s%.0f", i ? ", " : "", raw_mbps[i]);
  std::printf("], \"ratio\": [");
  for (size_t i = 0; i < raw_mbps.size(); ++i) std::printf("%s%.3f", i ? ", " : "", mbps[i] / raw_mbps[i]);
  std::printf("], \"connect_to_level0_ms\": [");
  for (size_t i = 0; i < level0_ms.size(); ++i) std::printf("%s%.2f", i ? ", " : "", level0_ms[i]);
  std::printf("], \"server_rss_kib\": %lld}\n", static_cast<long long>((*server)->RssKiB()));
  return 0;
}
