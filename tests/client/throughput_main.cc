// client_throughput: one client's streaming throughput from a real lfserve on
// loopback against iperf3 on the same loopback, side by side in one run, and
// the time from connect to level 0 complete. Prints one JSON object. Not a
// test (no assertions, not in ctest); run by hand:
//   build/tests/client/client_throughput [--levels 4] [--chunk-bytes 32768] [--runs 9]
//
// Each round runs, back to back (so machine load hits them alike):
//   iperf3   `iperf3 -s -1` + `iperf3 -c 127.0.0.1 -n BYTES -J` (the same byte
//            count as the stream; end.sum_received.bits_per_second)
//   store    lf Connection: handshake, subscribe, every chunk CRC-32C-checked and
//            its stored bytes kept (what a byte-identical copy of the file needs)
//   full     lf StreamClient into a PartialModel: the store work plus zstd
//            decoding of every compressed chunk (what a renderer needs)
//   raw_tcp  a bare loopback TCP stream of the same bytes (256 KiB writes/reads)
// Rates count from before connect to the stream's end; ratios are per round
// (lf / iperf3 of the same round), then the median over rounds is reported.
#include <fcntl.h>
#include <netinet/in.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/lib/stream_client.h"
#include "common/util/checksum.h"
#include "common/util/flags.h"
#include "tests/server/test_support.h"

extern char** environ;

namespace {

using Clock = std::chrono::steady_clock;

double Secs(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double LoadAverage() {
  std::ifstream f("/proc/loadavg");
  double l = -1;
  f >> l;
  return l;
}

// The same number of bytes through a bare loopback TCP connection (one
// sender thread, 256 KiB writes and reads).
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
  auto t0 = Clock::now();
  ::connect(c, reinterpret_cast<sockaddr*>(&a), sizeof a);
  std::vector<char> buf(256 * 1024);
  uint64_t got = 0;
  for (;;) {
    long r = ::recv(c, buf.data(), buf.size(), 0);
    if (r <= 0) break;
    got += static_cast<uint64_t>(r);
  }
  double secs = Secs(t0, Clock::now());
  sender.join();
  ::close(c);
  ::close(ls);
  return got * 8.0 / secs / 1e6;
}

uint16_t FreePort() {
  int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(s);
  return ntohs(a.sin_port);
}

// One iperf3 transfer of `bytes` over loopback; Mbit/s as the receiver saw it.
lf::StatusOr<double> Iperf3Mbps(const std::string& iperf3, uint64_t bytes) {
  const std::string port = std::to_string(FreePort());
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  std::vector<std::string> sargs = {iperf3, "-s", "-1", "-B", "127.0.0.1", "-p", port};
  std::vector<char*> sv;
  for (auto& a : sargs) sv.push_back(a.data());
  sv.push_back(nullptr);
  pid_t server = -1;
  int rc = posix_spawn(&server, iperf3.c_str(), &fa, nullptr, sv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return lf::Status::NotFound("cannot start " + iperf3 + ": " + std::strerror(rc));
  std::string out;
  lf::Status result = lf::Status::Unavailable("iperf3 client never connected");
  double mbps = 0;
  const std::string cmd = iperf3 + " -c 127.0.0.1 -p " + port + " -n " + std::to_string(bytes) + " -J 2>/dev/null";
  for (int attempt = 0; attempt < 100; ++attempt) {
    std::this_thread::sleep_for(std::chrono::milliseconds(attempt == 0 ? 30 : 50));
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) break;
    out.clear();
    char buf[4096];
    size_t k;
    while ((k = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, k);
    int st = ::pclose(p);
    auto j = nlohmann::json::parse(out, nullptr, false);
    if (st == 0 && !j.is_discarded() && j.contains("end") && j["end"].contains("sum_received")) {
      mbps = j["end"]["sum_received"]["bits_per_second"].get<double>() / 1e6;
      result = lf::Status::Ok();
      break;
    }
    if (!j.is_discarded() && j.contains("error")) {
      std::string e = j["error"].get<std::string>();
      result = lf::Status::Unavailable("iperf3: " + e);
      if (e.find("refused") == std::string::npos && e.find("connect") == std::string::npos) break;
    }
  }
  ::kill(server, SIGTERM);
  int st;
  ::waitpid(server, &st, 0);
  if (!result.ok()) return result;
  return mbps;
}

struct StreamResult {
  double mbps = 0, level0_ms = 0;
  uint64_t bytes = 0;
};

// "store": the client library's Connection, CRC + keep the stored bytes.
lf::StatusOr<StreamResult> StoreOnly(uint16_t port) {
  StreamResult r;
  auto t0 = Clock::now();
  lf::client::ConnectOptions co;
  co.port = port;
  LF_ASSIGN_OR_RETURN(auto conn, lf::client::Connection::Open(co));
  LF_RETURN_IF_ERROR(conn->Handshake("", "client_throughput", 30000).status());
  lf::proto::ClientMessage sub;
  sub.mutable_subscribe()->set_stream_id(1);
  sub.mutable_subscribe()->set_model("bench");
  sub.mutable_subscribe()->set_max_level(UINT32_MAX);
  LF_RETURN_IF_ERROR(conn->Send(sub));
  std::vector<std::string> kept;
  for (;;) {
    LF_ASSIGN_OR_RETURN(std::optional<lf::proto::ServerMessage> m, conn->Receive(60000));
    if (!m) return lf::Status::Unavailable("stream stalled");
    if (m->has_chunk()) {
      lf::proto::Chunk& c = *m->mutable_chunk();
      if (lf::Crc32c(c.data().data(), c.data().size()) != c.crc32c()) {
        return lf::Status::Corruption("chunk " + std::to_string(c.index()) + ": checksum mismatch");
      }
      r.bytes += c.data().size();
      if (kept.size() <= c.index()) kept.resize(c.index() + 1);
      kept[c.index()] = std::move(*c.mutable_data());
    } else if (m->has_level_complete() && m->level_complete().level() == 0) {
      r.level0_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    } else if (m->has_stream_complete()) {
      break;
    } else if (m->has_error()) {
      return lf::client::StatusFromError(m->error());
    }
  }
  r.mbps = r.bytes * 8.0 / Secs(t0, Clock::now()) / 1e6;
  return r;
}

// "full": StreamClient into a PartialModel (CRC, keep, decode).
lf::StatusOr<StreamResult> Full(uint16_t port) {
  StreamResult r;
  lf::client::StreamOptions o;
  o.connect.port = port;
  o.model = "bench";
  auto t0 = Clock::now();
  lf::client::StreamClient c(o);
  LF_RETURN_IF_ERROR(c.Start());
  c.WaitForLevel(0, 60000);
  auto t1 = Clock::now();
  LF_RETURN_IF_ERROR(c.Wait(600000));
  auto t2 = Clock::now();
  r.bytes = c.stats().bytes_received;
  r.mbps = r.bytes * 8.0 / Secs(t0, t2) / 1e6;
  r.level0_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  return r;
}

void PrintArray(const char* name, const std::vector<double>& v, const char* fmt) {
  std::printf("\"%s\": [", name);
  for (size_t i = 0; i < v.size(); ++i) {
    std::printf("%s", i ? ", " : "");
    std::printf(fmt, v[i]);
  }
  std::printf("], ");
}

}  // namespace

int main(int argc, char** argv) {
  int levels = 4, runs = 9;
  int64_t chunk_bytes = 32768;
  std::string iperf3 = "/usr/bin/iperf3";
  lf::Flags f("client_throughput",
              "Streams a synthetic SPP model from lfserve over loopback, side by side with iperf3, and times it.");
  lf::testing::AddSyntheticSppFlags(&f, &levels, &chunk_bytes);
  f.Add("--runs", &runs, "rounds (each: iperf3, store, full, raw TCP)");
  f.Add("--iperf3", &iperf3, "iperf3 binary (empty: skip iperf3)");
  std::string send_queue, low_water, threads = "2";
  f.Add("--send-queue-bytes", &send_queue, "lfserve --send-queue-bytes (empty: lfserve's default)");
  f.Add("--unsent-bytes-low-water", &low_water, "lfserve --unsent-bytes-low-water (empty: lfserve's default)");
  f.Add("--threads", &threads, "lfserve --threads");
  std::string compare;
  f.Add("--compare-lfserve", &compare,
        "another lfserve binary: each round also runs the store client against it (compare_* keys)");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  std::string dir = lf::testing::MakeTempDir("lf-throughput-");
  auto model = lf::testing::WriteSppModel(dir, "bench", levels, static_cast<size_t>(chunk_bytes));
  std::vector<std::string> server_args = {"--models", dir, "--log-level", "warn", "--threads", threads};
  if (!send_queue.empty()) server_args.insert(server_args.end(), {"--send-queue-bytes", send_queue});
  if (!low_water.empty()) server_args.insert(server_args.end(), {"--unsent-bytes-low-water", low_water});
  auto server = lf::testing::ServerProcess::Start(server_args);
  if (!server.ok()) {
    std::fprintf(stderr, "client_throughput: %s\n", server.status().ToString().c_str());
    return 1;
  }
  const uint16_t port = (*server)->port();
  std::unique_ptr<lf::testing::ServerProcess> other;
  if (!compare.empty()) {
    auto o = lf::testing::ServerProcess::Start(server_args, compare);
    if (!o.ok()) {
      std::fprintf(stderr, "client_throughput: %s: %s\n", compare.c_str(), o.status().ToString().c_str());
      return 1;
    }
    other = std::move(*o);
  }
  std::vector<double> cmp_store, cmp_ratio;
  std::vector<double> ip, store, full, raw, store_ratio, full_ratio, l0_store, l0_full, load;
  uint64_t bytes = 0;
  for (int r = 0; r < runs; ++r) {
    load.push_back(LoadAverage());
    auto st = StoreOnly(port);
    if (!st.ok()) {
      std::fprintf(stderr, "client_throughput: store: %s\n", st.status().ToString().c_str());
      return 1;
    }
    bytes = st->bytes;
    double ipm = 0;
    if (!iperf3.empty()) {
      auto i = Iperf3Mbps(iperf3, bytes);
      if (!i.ok()) {
        std::fprintf(stderr, "client_throughput: %s\n", i.status().ToString().c_str());
        return 1;
      }
      ipm = *i;
    }
    if (other) {
      auto cs = StoreOnly(other->port());
      if (!cs.ok()) {
        std::fprintf(stderr, "client_throughput: compare store: %s\n", cs.status().ToString().c_str());
        return 1;
      }
      cmp_store.push_back(cs->mbps);
      if (ipm > 0) cmp_ratio.push_back(cs->mbps / ipm);
    }
    auto fu = Full(port);
    if (!fu.ok()) {
      std::fprintf(stderr, "client_throughput: full: %s\n", fu.status().ToString().c_str());
      return 1;
    }
    raw.push_back(RawTcpMbps(bytes));
    store.push_back(st->mbps);
    full.push_back(fu->mbps);
    l0_store.push_back(st->level0_ms);
    l0_full.push_back(fu->level0_ms);
    if (ipm > 0) {
      ip.push_back(ipm);
      store_ratio.push_back(st->mbps / ipm);
      full_ratio.push_back(fu->mbps / ipm);
    }
  }
  std::printf("{\"model_bytes\": %zu, \"stream_bytes\": %llu, \"runs\": %d, ", model.bytes.size(),
              static_cast<unsigned long long>(bytes), runs);
  PrintArray("load_average", load, "%.1f");
  PrintArray("iperf3_mbit_per_s", ip, "%.0f");
  PrintArray("store_mbit_per_s", store, "%.0f");
  PrintArray("full_mbit_per_s", full, "%.0f");
  PrintArray("raw_tcp_mbit_per_s", raw, "%.0f");
  PrintArray("store_ratio", store_ratio, "%.3f");
  PrintArray("full_ratio", full_ratio, "%.3f");
  PrintArray("connect_to_level0_ms_full", l0_full, "%.2f");
  if (other) {
    PrintArray("compare_store_mbit_per_s", cmp_store, "%.0f");
    PrintArray("compare_store_ratio", cmp_ratio, "%.3f");
    std::printf("\"compare_median\": {\"store_mbit_per_s\": %.0f, \"store_ratio\": %.3f}, ", Median(cmp_store),
                Median(cmp_ratio));
  }
  std::printf("\"median\": {\"iperf3_mbit_per_s\": %.0f, \"store_mbit_per_s\": %.0f, \"full_mbit_per_s\": %.0f, "
              "\"raw_tcp_mbit_per_s\": %.0f, \"store_ratio\": %.3f, \"full_ratio\": %.3f, "
              "\"connect_to_level0_ms_store\": %.2f, \"connect_to_level0_ms_full\": %.2f, \"load_average\": %.1f}, ",
              Median(ip), Median(store), Median(full), Median(raw), Median(store_ratio), Median(full_ratio),
              Median(l0_store), Median(l0_full), Median(load));
  rusage ru{};
  ::getrusage(RUSAGE_SELF, &ru);
  std::printf("\"client_max_rss_kib\": %ld, \"server_rss_kib\": %lld}\n", ru.ru_maxrss,
              static_cast<long long>((*server)->RssKiB()));
  return 0;
}
